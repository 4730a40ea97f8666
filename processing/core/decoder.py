"""Streaming line-in decoder (SIGNAL.md). INTERFACE ONLY for now: being implemented.

    d = StreamDecoder(DecoderSettings(sample_rate_hz=48000))
    frames = Frames.concat([d.feed(block) for block in blocks] + [d.flush()])

`block` is float32/float64 of shape (n, 2) (left, right as recorded, full scale ±1).
`decode(x, settings)` is exactly `feed(x)` + `flush()`.
"""
