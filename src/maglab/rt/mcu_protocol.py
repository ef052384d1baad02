"""Messages between the host and the microcontroller on a serial line (the ``serial`` backend), each one frame of
:mod:`maglab.rt.framing` (the emulator link's COBS + CRC-16 framing); layouts in docs/real-time.md.

``sample`` (MCU -> host, kind 16, seq = the MCU's sample index): stamp_us u32 (the MCU's clock, wraps), sensor
f32 (V or m), coil current f32 (A, NaN when not measured), command f32 (the driver input in force, V), status u8
(:data:`STATUS_BITS`), firmware signature u16 (:func:`maglab.rt.firmware.signature`), frames rejected u16 (wraps),
then the seq of the last host frame accepted u32 and its arrival on the MCU's clock u32 (us, wraps; both 0 before
the first), which give the host its clock offset from frames whose send time it knows exactly.
``command`` (host -> MCU, kind 17, "io" mode) and ``reference`` (kind 18, "controller" mode), seq = the host's
frame count: answered sample seq u32, then the driver input (V) or the reference gap (m) as f32.
``safe`` (host -> MCU, kind 19): empty; the coil off, latched until the MCU is reset.
"""

import struct

KIND_SAMPLE, KIND_COMMAND, KIND_REFERENCE, KIND_SAFE = 16, 17, 18, 19
SAMPLE = struct.Struct("<IfffBHHII")
HOST = struct.Struct("<If")
# the twin's meaning for bits 1, 2, 4 (maglab.rt.protocol), then the MCU's own
STATUS_HOST_SILENT, STATUS_DAC_CLIPPED, STATUS_ADC_CLIPPED = 1, 2, 4
STATUS_HOST_SAFE, STATUS_RUNNING, STATUS_CONTROLLER = 8, 16, 32
STATUS_BITS = {"HOST_SILENT": STATUS_HOST_SILENT, "DAC_CLIPPED": STATUS_DAC_CLIPPED,
               "ADC_CLIPPED": STATUS_ADC_CLIPPED, "HOST_SAFE": STATUS_HOST_SAFE, "RUNNING": STATUS_RUNNING,
               "CONTROLLER": STATUS_CONTROLLER}
KINDS = {"SAMPLE": KIND_SAMPLE, "COMMAND": KIND_COMMAND, "REFERENCE": KIND_REFERENCE, "SAFE": KIND_SAFE}
MAX_COMMAND_AGE = 1   # the MCU applies a command answering its newest sample or the one before
