"""linein-mocap desktop processing: decode, calibrate, orient, chain, export, retime, warp."""
