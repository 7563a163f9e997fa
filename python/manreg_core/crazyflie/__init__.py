"""Flying a Crazyflie with manreg: unit and frame conversions, a CRTP emulator that an
unmodified cflib connects to, and a ground station (``manreg fly``).

Only :mod:`.convert` and :mod:`.emulator` work without cflib; the ground station imports
cflib when it connects (``pip install ".[crazyflie]"``). See docs/crazyflie.md.
"""
