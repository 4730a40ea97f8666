"""Retiming keyframes to the actor's performance (thesis §5.3 and §7; docs/RETIMING.md).

accel      eq. 18-19 on the keyed object, eq. 21 on the sensor, the predicted sensor curve
peaks      eq. 20 peaks with defaults from the curve
pairing    the thesis's paired-peaks map, the peaks file
peakstore  where the peaks are kept (a peaks file or a take's edits.toml), stored or detected
features   amplitude-invariant features for DTW
dtw        banded, slope-limited DTW (numpy; dtaidistance as an alternative engine)
timemap    the monotone time map, its confidence, CSV
keys       the JSON key format, a BVH as keys, the object's sampled path
performance  a sensor's calibrated accelerations from a take or a capture
pipeline   curves -> time map for either method
apply      moving keys, resampling a BVH
"""
