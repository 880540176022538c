# unit slip: efficiency in percent
name: pct
generator:
  efficiency: 92
