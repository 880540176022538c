# unknown turbine preset
name: badturb
turbine: sloth2011
controllers: [aftc]
scenarios: [nominal7]
secondary_normalize: null
