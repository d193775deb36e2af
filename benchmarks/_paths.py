"""Where the benchmarks find the shared records (../shared/records beside the
checkout; they are never copied into the project)."""

from pathlib import Path


RECORDS = Path(__file__).resolve().parents[2] / "shared" / "records"
#: Kobe, Takarazuka 000 (4096 samples, dt 0.01 s, cm/s^2): the benchmarks' record.
KOBE = RECORDS / "kobe_takarazuka_000.slammer_full_cmps2.txt"
