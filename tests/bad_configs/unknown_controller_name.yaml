# unknown controller name in a study
name: badctrl
controllers:
  - aftc
  - aftx
scenarios: [nominal7, fault15]
