# a list, not a mapping
- nominal7
- fault15
