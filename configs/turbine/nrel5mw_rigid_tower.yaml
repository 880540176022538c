# The NREL 5 MW with a rigid tower (issue 18, a diagnostic): nrel5mw with the fore-aft tower mode
# switched off, which is what the LPV design model (and the paper's model, Sec. II) assumes. On the
# flexible tower the AFTC (and the PFTC at 15 % air) diverge; on this one they do not (docs/nrel5mw.md).
name: nrel5mw_rigid_tower
preset: nrel5mw
tower:
  enabled: false                  # no fore-aft mode; the tower geometry still shapes the tower shadow
