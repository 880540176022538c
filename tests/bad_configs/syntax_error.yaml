# YAML syntax error: unclosed flow list
name: broken
controllers: [aftc, pftc
scenarios: [nominal7]
