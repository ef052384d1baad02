"""Run logs that lose nothing silently: the loop stores each cycle's row in a preallocated ring buffer, a writer
thread drains it in chunks to disk.

Formats: ``parquet`` (a folder of chunk files ``samples-NNNNNN.parquet``, each written whole then renamed, so a
crash loses at most the chunk being written; read them back with ``pyarrow.parquet.read_table(folder)``) or
``csv`` (``samples.csv``, appended and flushed per chunk). When the ring is full the loop drops the row and counts
it (``lost``); the count is reported with the run, never silent. The column names carry their units
(``LOG_COLUMNS``); the Parquet schema also holds them as metadata.
"""

import csv
import json
import os
import threading
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from maglab.rt.errors import RealTimeError

LOG_COLUMNS = ("cycle", "time_s", "lateness_s", "execution_s", "sample_seq", "sample_age_s", "sensor_output",
               "measured_gap_m", "reference_m", "error_m", "control_V", "command_V", "current_A", "true_gap_m",
               "driver_output", "contact", "verdict", "twin_status")
UNITS = {"cycle": "1", "time_s": "s", "lateness_s": "s", "execution_s": "s", "sample_seq": "1",
         "sample_age_s": "s", "sensor_output": "V or m (the sensor's unit)", "measured_gap_m": "m",
         "reference_m": "m", "error_m": "m", "control_V": "V", "command_V": "V", "current_A": "A",
         "true_gap_m": "m", "driver_output": "V or A (the driver's output)", "contact": "-1 face, +1 support, 0",
         "verdict": "0 fresh, 1 hold, 2 safe state", "twin_status": "protocol.STATUS_* bits"}
COLUMN = {name: j for j, name in enumerate(LOG_COLUMNS)}
FORMATS = ("parquet", "csv")


class RunLog:
    """Ring buffer + writer thread into ``folder``.

    Parameters
    ----------
    folder : path
        Created if missing; holds the samples and ``events.json``.
    fmt : {"parquet", "csv"}
    capacity : int
        Rows the ring holds (the loop drops rows, counted, when the writer falls this far behind).
    chunk_rows : int
        The writer writes at most this many rows per chunk.
    flush_interval_s : float
        How often the writer drains the ring: when the loop kicks it (:meth:`kick`, right after a cycle's work,
        so its chunk is written while the loop sleeps), or at the latest this long after its last drain.
    """

    def __init__(self, folder, fmt="parquet", capacity=1 << 16, chunk_rows=4096, flush_interval_s=1.0):
        if fmt not in FORMATS:
            raise RealTimeError(f"The 'log format' parameter must be one of {', '.join(FORMATS)}. Got {fmt!r}.")
        self.folder = Path(folder)
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise RealTimeError(f"Cannot create the log folder '{folder}': {error.strerror or error}.") from None
        if any(self.folder.glob("samples*")):
            raise RealTimeError(f"The log folder '{folder}' already holds a run's samples; choose a new folder.")
        self.fmt = fmt
        self.ring = np.zeros((capacity, len(LOG_COLUMNS)))
        self.capacity = capacity
        self.chunk_rows = chunk_rows
        self.flush_interval_s = flush_interval_s
        self.head = 0      # rows stored by the loop (written by the loop only)
        self.tail = 0      # rows written to disk (written by the writer only)
        self.lost = 0
        self.written = 0
        self.chunks = 0
        self.error = None
        self._stop = threading.Event()
        self._kick = threading.Event()
        self._thread = threading.Thread(target=self._run, name="maglab-rt-log", daemon=True)
        self._csv = None

    @property
    def path(self):
        """Where the samples go: the folder (parquet) or the CSV file."""
        return self.folder if self.fmt == "parquet" else self.folder / "samples.csv"

    def start(self):
        if self.fmt == "csv":
            self._csv = open(self.folder / "samples.csv", "w", newline="")
            csv.writer(self._csv).writerow(LOG_COLUMNS)
            self._csv.flush()
        self._thread.start()

    def slot(self):
        """The ring row the loop may fill now, or -1 when the ring is full (the row is then counted as lost)."""
        if self.head - self.tail >= self.capacity:
            self.lost += 1
            return -1
        return self.head % self.capacity

    def commit(self):
        """Publish the row filled in :meth:`slot`."""
        self.head += 1

    def kick(self):
        """Wake the writer now (the loop calls this once per flush interval, after a cycle's work)."""
        self._kick.set()

    def _drain(self):
        while self.tail < self.head:
            start = self.tail % self.capacity
            count = min(self.head - self.tail, self.capacity - start, self.chunk_rows)
            self._write(self.ring[start:start + count].copy())
            self.tail += count
            self.written += count

    def _write(self, rows):
        if self.fmt == "csv":
            writer = csv.writer(self._csv)
            writer.writerows(rows.tolist())
            self._csv.flush()
        else:
            table = pa.table({name: rows[:, j] for j, name in enumerate(LOG_COLUMNS)})
            table = table.replace_schema_metadata({"units": json.dumps(UNITS)})
            final = self.folder / f"samples-{self.chunks:06d}.parquet"
            temporary = final.with_name("." + final.name + ".tmp")
            pq.write_table(table, temporary)
            os.replace(temporary, final)
        self.chunks += 1

    def _run(self):
        try:
            while not self._stop.is_set():
                self._kick.wait(self.flush_interval_s)
                self._kick.clear()
                self._drain()
            self._drain()
        except OSError as error:  # a full disk or a removed folder: reported with the run
            self.error = f"{error.strerror or error}"

    def close(self, events=()):
        """Stop the writer after it has written every stored row; write ``events.json``. Returns the folder."""
        self._stop.set()
        self._kick.set()
        if self._thread.is_alive():
            self._thread.join()
        if self._csv is not None:
            self._csv.close()
        with open(self.folder / "events.json", "w") as handle:
            json.dump([e.to_dict() for e in events], handle, indent=2)
        return self.folder


def read_log(folder):
    """The logged rows of a run (an (n, len(LOG_COLUMNS)) array, in cycle order) from its folder."""
    folder = Path(folder)
    if (folder / "samples.csv").exists():
        data = np.loadtxt(folder / "samples.csv", delimiter=",", skiprows=1, ndmin=2)
        return data.reshape(-1, len(LOG_COLUMNS))
    files = sorted(folder.glob("samples-*.parquet"))
    if not files:
        return np.zeros((0, len(LOG_COLUMNS)))
    table = pa.concat_tables([pq.read_table(f) for f in files])
    return np.column_stack([table.column(name).to_numpy() for name in LOG_COLUMNS])
