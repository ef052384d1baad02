"""Run logs that lose nothing silently: the loop stores each cycle's row in a preallocated ring buffer, a writer
(a thread, or for real-time runs a process sharing the ring's memory) drains it in chunks to disk.

Formats: ``parquet`` (a folder of chunk files ``samples-NNNNNN.parquet``, each written whole then renamed, so a
crash loses at most the chunk being written; read them back with ``pyarrow.parquet.read_table(folder)``) or
``csv`` (``samples.csv``, appended and flushed per chunk). When the ring is full the loop drops the row and counts
it (``lost``); the count is reported with the run, never silent. The column names carry their units
(``LOG_COLUMNS``); the Parquet schema also holds them as metadata.
"""

import csv
import json
import multiprocessing
import os
import threading
from multiprocessing import shared_memory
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


HEAD, TAIL, WRITTEN, CHUNKS = range(4)   # the shared counters: rows stored, rows written, rows written, chunks
N_COUNTERS = 8


class ChunkWriter:
    """Writes the ring's rows to ``folder`` in chunks: a Parquet file per chunk, or appended CSV lines."""

    def __init__(self, folder, fmt):
        self.folder, self.fmt = Path(folder), fmt
        self.chunks = 0
        self._csv = None
        if fmt == "csv":
            self._csv = open(self.folder / "samples.csv", "w", newline="")  # noqa: SIM115 - closed in close()
            csv.writer(self._csv).writerow(LOG_COLUMNS)
            self._csv.flush()

    def write(self, rows):
        if self._csv is not None:
            csv.writer(self._csv).writerows(rows.tolist())
            self._csv.flush()
        else:
            table = pa.table({name: rows[:, j] for j, name in enumerate(LOG_COLUMNS)})
            table = table.replace_schema_metadata({"units": json.dumps(UNITS)})
            final = self.folder / f"samples-{self.chunks:06d}.parquet"
            temporary = final.with_name("." + final.name + ".tmp")
            pq.write_table(table, temporary)
            os.replace(temporary, final)
        self.chunks += 1

    def close(self):
        if self._csv is not None:
            self._csv.close()


def drain(ring, counters, writer, chunk_rows):
    """Write the rows stored since the last drain (counters[TAIL] up to counters[HEAD]) in chunks."""
    capacity = ring.shape[0]
    while counters[TAIL] < counters[HEAD]:
        tail = int(counters[TAIL])
        start = tail % capacity
        count = min(int(counters[HEAD]) - tail, capacity - start, chunk_rows)
        writer.write(ring[start:start + count].copy())
        counters[TAIL] = tail + count
        counters[WRITTEN] += count
        counters[CHUNKS] = writer.chunks


def write_loop(folder, fmt, ring, counters, chunk_rows, flush_interval_s, wake, stop):
    """The writer's loop (a thread's or a process's): drain every flush interval, or when ``wake`` (None: only
    ``stop``) is set, until ``stop`` is set; then drain what is left. Returns the error text (a full disk, a
    removed folder) or None."""
    writer = None
    try:
        writer = ChunkWriter(folder, fmt)
        while not stop.is_set():
            (wake or stop).wait(flush_interval_s)
            if wake is not None:
                wake.clear()
            drain(ring, counters, writer, chunk_rows)
        drain(ring, counters, writer, chunk_rows)
        return None
    except OSError as error:
        return f"{error.strerror or error}"
    finally:
        if writer is not None:
            writer.close()


def _writer_process(folder, fmt, shm_name, capacity, chunk_rows, flush_interval_s, stop, report):
    """The writer in its own process: the ring and counters live in the shared memory ``shm_name``."""
    shm = shared_memory.SharedMemory(name=shm_name)
    try:
        counters, ring = _views(shm.buf, capacity)
        report.send(write_loop(folder, fmt, ring, counters, chunk_rows, flush_interval_s, None, stop))
        del counters, ring
    finally:
        shm.close()


def _views(buffer, capacity):
    counters = np.ndarray(N_COUNTERS, dtype=np.int64, buffer=buffer)
    ring = np.ndarray((capacity, len(LOG_COLUMNS)), dtype=np.float64, buffer=buffer, offset=8 * N_COUNTERS)
    return counters, ring


class RunLog:
    """Ring buffer + writer (a thread, or a process) into ``folder``.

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
        How often the writer drains the ring. A writer thread is kicked by the loop (:meth:`kick`, right after a
        cycle's work, so its chunk is written while the loop sleeps), or drains at the latest this long after its
        last drain.
    process : bool
        Run the writer in its own process, the ring in shared memory (real-time runs: the writer then never holds
        the loop's GIL; x86-64 keeps the loop's stores in order, so the writer sees a row before the count that
        publishes it). A thread otherwise (simulated time, where it costs nothing and starts at once).
    """

    def __init__(self, folder, fmt="parquet", capacity=1 << 16, chunk_rows=4096, flush_interval_s=1.0,
                 process=False):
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
        self.capacity = capacity
        self.chunk_rows = chunk_rows
        self.flush_interval_s = flush_interval_s
        self.process = bool(process)
        self.head = 0      # rows stored by the loop (written by the loop only)
        self.lost = 0
        self.error = None
        self._shm = None
        if self.process:
            self._shm = shared_memory.SharedMemory(create=True, size=8 * (N_COUNTERS + capacity * len(LOG_COLUMNS)))
            self._counters, self.ring = _views(self._shm.buf, capacity)
            self._counters[:] = 0
        else:
            self._counters, self.ring = np.zeros(N_COUNTERS, dtype=np.int64), np.zeros((capacity, len(LOG_COLUMNS)))
        self._worker = None
        self._stop = self._wake = self._report = None

    @property
    def path(self):
        """Where the samples go: the folder (parquet) or the CSV file."""
        return self.folder if self.fmt == "parquet" else self.folder / "samples.csv"

    @property
    def written(self):
        """Rows written to disk so far."""
        return int(self._counters[WRITTEN])

    @property
    def chunks(self):
        return int(self._counters[CHUNKS])

    def start(self):
        """Start the writer (a spawned process takes about a second to start; the ring holds the rows meanwhile)."""
        args = (self.folder, self.fmt)
        if self.process:
            context = multiprocessing.get_context("spawn")
            self._stop = context.Event()
            self._report, child = context.Pipe(duplex=False)
            self._worker = context.Process(target=_writer_process, name="maglab-rt-log", daemon=True,
                                           args=(*args, self._shm.name, self.capacity, self.chunk_rows,
                                                 self.flush_interval_s, self._stop, child))
        else:
            self._stop, self._wake = threading.Event(), threading.Event()
            self._worker = threading.Thread(target=self._thread_main, name="maglab-rt-log", daemon=True,
                                            args=(*args, self.ring, self._counters, self.chunk_rows,
                                                  self.flush_interval_s, self._wake, self._stop))
        self._worker.start()

    def _thread_main(self, *args):
        self.error = write_loop(*args)

    def slot(self):
        """The ring row the loop may fill now, or -1 when the ring is full (the row is then counted as lost)."""
        if self.head - self._counters[TAIL] >= self.capacity:
            self.lost += 1
            return -1
        return self.head % self.capacity

    def commit(self):
        """Publish the row filled in :meth:`slot`."""
        self.head += 1
        self._counters[HEAD] = self.head

    def kick(self):
        """Wake a writer thread now (the loop calls this once per flush interval, after a cycle's work); a writer
        process keeps its own pace."""
        if self._wake is not None:
            self._wake.set()

    def close(self, events=()):
        """Stop the writer after it has written every stored row; write ``events.json``. Returns the folder.
        Rows a dead writer process did not write are counted as lost."""
        if self._worker is not None:
            self._stop.set()
            if self._wake is not None:
                self._wake.set()
            self._worker.join()
            if self.process:
                self.error = self._report.recv() if self._report.poll() else \
                    f"the log writer process ended with status {self._worker.exitcode}"
                self.lost += self.head - int(self._counters[TAIL])
            self._worker = None
        if self._shm is not None:
            self._counters, self.ring = self._counters.copy(), self.ring.copy()  # release the shared buffer
            self._shm.close()
            self._shm.unlink()
            self._shm = None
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
