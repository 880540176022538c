# the normalising case must be one of the study cases
name: badnorm
controllers: [pftc, reference]
scenarios: [nominal7, fault15]
normalize: {controller: aftc, scenario: nominal7}
secondary_normalize: null
