# YAML syntax error: tab indentation
name: tabs
drive_train:
	rotor_inertia: 55e6
