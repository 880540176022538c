# missing required key: a study without scenarios
name: noscen
controllers: [aftc]
normalize: {controller: aftc, scenario: nominal7}
secondary_normalize: null
