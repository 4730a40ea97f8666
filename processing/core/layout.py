"""The board's multiplexer layout (SIGNAL.md, "The board")."""

N_SENSORS = 5
AXES = "xyz"
N_VALUES = N_SENSORS * len(AXES)  # inputs 0..14: s1 x,y,z ... s5 x,y,z
N_SLOTS = 16  # one cycle: 15 axis voltages and the reference
REF_SLOT = 15
SYNC_HIGH_FIRST_SLOT = 8  # MSB of the slot counter: low in slots 0..7, high in 8..15

NOMINAL_CYCLE_HZ = 60.0
CYCLE_HZ_RANGE = (50.0, 70.0)  # an RC (555) timer, not a clock

VALUE_COLUMNS = tuple(f"s{s + 1}_{a}" for s in range(N_SENSORS) for a in AXES)
