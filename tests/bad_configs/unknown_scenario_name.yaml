# unknown scenario name in a study
name: badscen
controllers: [aftc, reference]
scenarios:
  - nominal7
  - fault16
secondary_normalize: null
