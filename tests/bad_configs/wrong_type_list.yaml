# wrong type: a string where a list of names is expected
name: wrongtype_list
controllers: aftc
scenarios: [nominal7]
secondary_normalize: null
