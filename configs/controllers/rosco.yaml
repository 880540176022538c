# NREL's ROSCO 2.10.6 (Abbas et al., Wind Energ. Sci. 2022): the compiled libdiscon.so of the rosco wheel,
# called at every 100 Hz control sample through the Bladed avrSWAP interface (issue 18, docs/nrel5mw.md).
# Install: pip install --no-deps rosco==2.10.6 (make install does it). Tuned by NREL for the NREL 5 MW:
# run it on turbine nrel5mw (study nrel5mw_table1).
name: rosco
type: rosco
discon_in: null        # null: the wheel's Examples/Test_Cases/NREL-5MW/DISCON.IN (its Cp file resolved next to it)
library: null          # null: rosco/lib/libdiscon.so of the installed wheel
logging_level: 0       # overrides the file's LoggingLevel 1 (a .dbg line per sample, ~100 MB per 5000 s run)
