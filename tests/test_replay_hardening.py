"""`vehcan replay` on whatever a user gives it (issue 11 item 11): one-line errors and a non-zero
exit when nothing usable was found, never a traceback; the CSV written atomically; --channel for
multi-bus logs; the validity summary; bounded memory on huge lines; restarts that do not rebuild
the DBC and the configuration."""
import csv
import math
import random
import subprocess
import sys
import tracemalloc

import pytest

from sim_ecu.ecu import write_log
from vehcan import replay as replay_module
from vehcan.can import logs
from vehcan.can.bus import LogError, LogInfo, read_log
from vehcan.cli import main as vehcan_main
from vehcan.replay import ReplayError, replay, run_replay

SENSOR_IDS = (0x100, 0x101, 0x110, 0x120, 0x121, 0x130)
#: the head of a .asc as python-can's ASCWriter writes it
ASC_HEAD = ("date Thu Dec 17 23:27:43.989 2026\nbase hex  timestamps absolute\n"
            "internal events logged\nBegin Triggerblock Thu Jan 01 00:00:01.0 1970\n"
            " 0.000000 Start of measurement\n")


@pytest.fixture(scope="module")
def dlc(run_manoeuvre):
    return run_manoeuvre("dlc-dry", 0)


@pytest.fixture(scope="module")
def drive_lines(dlc, tmp_path_factory):
    """One drive's candump -L lines (sensor and truth frames, channel vcan0)."""
    log = tmp_path_factory.mktemp("drive") / "drive.log"
    write_log(dlc, log)
    return log.read_text().splitlines(keepends=True)


def _cli(args, capsys) -> tuple[int, list[str], str]:
    rc = vehcan_main(["replay", *map(str, args)])
    captured = capsys.readouterr()
    return rc, captured.err.strip().splitlines(), captured.out


def _left(tmp_path) -> set[str]:
    return {p.name for p in tmp_path.iterdir()}


def _bad_inputs(tmp_path, drive_lines, dlc) -> dict:
    """name -> (file, what the one error line must say)."""
    rng = random.Random(3)
    files = {}

    def put(name, content, needle):
        path = tmp_path / name
        path.write_bytes(content if isinstance(content, bytes) else content.encode())
        files[name] = (path, needle)

    put("empty.log", b"", "the file is empty")
    put("binary.log", rng.randbytes(20000), "no vehcan sensor frames")
    put("binary.asc", rng.randbytes(20000), "no vehcan sensor frames")
    put("garbage.log", "hello\nthis is not\na candump log\n", "3 lines, 0 frames")
    put("nan.log", "(nan) vcan0 100#BA00000000000000 R\n", "NaN/infinite timestamp")
    put("bad.asc", ASC_HEAD + " 0.010000 1  100             Rx   d 8 zz 00 00 00 00 00 00 00\n",
        "not a readable ASC log (at line 6")
    put("bad.csv", "timestamp,arbitration_id,extended,remote,error,dlc,data\n1.0,0x100\n",
        "not a readable CSV log")
    put("headerless.csv", "1.0,0x100,0,0,0,8,AAAAAAAAAAA=\n", "not a python-can CSV log")
    put("empty.blf", b"", "the file is empty")
    put("bad.blf", rng.randbytes(5000), "not a readable BLF log")
    put("unrelated.log", "".join(f"({1.7e9 + k * 0.01:.6f}) can0 {rng.choice([0x200, 0x7DF]):03X}#"
                                 f"{rng.randbytes(8).hex()}\n" for k in range(2000)),
        "IDs seen: 0x200 0x7DF")
    # another car: vehcan's IDs, payloads that are not vehcan's (the E2E check rejects them)
    put("other-car.log", "".join(f"({1.7e9 + k * 0.01 / 6:.6f}) can0 {SENSOR_IDS[k % 6]:03X}#"
                                 f"{rng.randbytes(8).hex()}\n" for k in range(6000)),
        "a log of another car or DBC?")
    sim_csv = tmp_path / "simulate.csv"
    dlc.write_csv(sim_csv)            # `sim-ecu simulate`'s output given by mistake
    files["simulate.csv"] = (sim_csv, "sim-ecu simulate")
    (tmp_path / "a-directory.log").mkdir()
    files["a-directory.log"] = (tmp_path / "a-directory.log", "is not a regular file (a directory)")
    files["missing.log"] = (tmp_path / "missing.log", "no such log file")
    return files


CASES = ["empty.log", "binary.log", "binary.asc", "garbage.log", "nan.log", "bad.asc", "bad.csv",
         "headerless.csv", "empty.blf", "bad.blf", "unrelated.log", "other-car.log", "simulate.csv",
         "a-directory.log", "missing.log"]


@pytest.mark.parametrize("name", CASES)
def test_a_log_with_nothing_usable_is_one_line_exit_1_and_no_csv(tmp_path, drive_lines, dlc,
                                                                capsys, name):
    path, needle = _bad_inputs(tmp_path, drive_lines, dlc)[name]
    before = _left(tmp_path)
    rc, err, out = _cli([path, "--out", tmp_path / "out.csv"], capsys)
    assert rc == 1, (err, out)
    assert len(err) == 1 and err[0].startswith("vehcan: error: "), err
    assert needle in err[0]
    assert "Traceback" not in err[0] and out == ""
    assert _left(tmp_path) == before, "no CSV (not even a header-only one), no temporary file"


def test_the_acceptance_trio_as_a_user_runs_it(tmp_path, dlc):
    """The issue's acceptance: an empty file, a binary file and a CSV, in a real process."""
    (tmp_path / "empty.log").write_bytes(b"")
    (tmp_path / "binary.log").write_bytes(random.Random(1).randbytes(50000))
    dlc.write_csv(tmp_path / "table.csv")
    for name in ("empty.log", "binary.log", "table.csv"):
        res = subprocess.run([sys.executable, "-m", "vehcan.cli", "replay", str(tmp_path / name),
                              "--out", str(tmp_path / "x.csv")], capture_output=True, text=True,
                             timeout=120)
        assert res.returncode == 1, res.stderr
        assert len(res.stderr.strip().splitlines()) == 1 and "Traceback" not in res.stderr
        assert not (tmp_path / "x.csv").exists()
        assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_a_failed_replay_leaves_an_existing_output_as_it_was(tmp_path, capsys):
    out = tmp_path / "out.csv"
    out.write_text("yesterday's results\n")
    (tmp_path / "garbage.log").write_text("nothing here\n")
    for log in ("garbage.log", "missing.log"):
        rc, err, _ = _cli([tmp_path / log, "--out", out], capsys)
        assert rc == 1 and len(err) == 1
        assert out.read_text() == "yesterday's results\n"


def test_nan_and_infinite_timestamps_are_skipped_not_fatal(tmp_path, drive_lines):
    """(nan) and (inf) lines inside a drive (an inf before a restart used to be an
    OverflowError): skipped, counted, the drive replays as without them."""
    clean, dirty = tmp_path / "clean.log", tmp_path / "dirty.log"
    clean.write_text("".join(drive_lines))
    bad = ["(nan) vcan0 100#BA00000000000000 R\n", "(inf) vcan0 101#DF00000000000000 R\n",
           "(-inf) vcan0 110#D9A0233AA2233A02 R\n"]
    dirty.write_text("".join(drive_lines[:500] + bad + drive_lines[500:]))
    a = run_replay(clean, tmp_path / "a.csv", jobs=1)
    b = run_replay(dirty, tmp_path / "b.csv", jobs=1)
    assert b.log.nonfinite == 3 and b.samples == a.samples
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()


def _two_buses(drive_lines) -> str:
    """A `candump -L any` log: the same sensor frames on can0 and on can1, interleaved."""
    out = []
    for line in drive_lines:
        stamp, rest = line.split(")", 1)
        out.append(line.replace(" vcan0 ", " can0 "))
        out.append(f"({float(stamp[1:]) + 0.003:.6f}){rest}".replace(" vcan0 ", " can1 "))
    return "".join(out)


def test_sensor_frames_from_two_channels_need_channel(tmp_path, drive_lines, capsys):
    log = tmp_path / "any.log"
    log.write_text(_two_buses(drive_lines))
    rc, err, _ = _cli([log, "--out", tmp_path / "x.csv"], capsys)
    assert rc == 1 and len(err) == 1
    assert "'can0'" in err[0] and "'can1'" in err[0] and "--channel" in err[0]
    assert not (tmp_path / "x.csv").exists()
    # one channel at a time: exactly the CSV of that bus alone
    alone = tmp_path / "can1.log"
    alone.write_text("".join(line for line in _two_buses(drive_lines).splitlines(keepends=True)
                             if " can1 " in line))
    replay(alone, tmp_path / "alone.csv", jobs=1)
    for jobs in ("1", "2"):
        rc, err, out = _cli([log, "--out", tmp_path / "x.csv", "--channel", "can1", "--jobs", jobs],
                            capsys)
        assert rc == 0, err
        assert (tmp_path / "x.csv").read_bytes() == (tmp_path / "alone.csv").read_bytes()
        assert "sensor frames on other channels" in out
    rc, err, _ = _cli([log, "--out", tmp_path / "y.csv", "--channel", "can7"], capsys)
    assert rc == 1 and "on channel 'can7'" in err[0] and "can0, can1" in err[0]


def test_the_summary_says_how_much_of_each_estimate_was_valid(tmp_path, drive_lines, capsys):
    log = tmp_path / "drive.log"
    # a stretch without the IMU: Fy, roll, pitch, mass... lose validity for a while
    log.write_text("".join(line for i, line in enumerate(drive_lines)
                           if not (3000 <= i < 4000 and (" 120#" in line or " 121#" in line))))
    rc, err, out = _cli([log, "--out", tmp_path / "x.csv"], capsys)
    assert rc == 0, err
    line = next(line for line in out.splitlines() if line.startswith("valid (% of samples): "))
    shown = dict(item.rsplit(" ", 1) for item in line.split(": ", 1)[1].split(", "))
    assert list(shown) == ["Fx", "Fy", "Fz", "slip", "mass", "Vx", "roll", "pitch"]
    rows = list(csv.DictReader(open(tmp_path / "x.csv")))[1:]          # [0]: the units
    for name, cols in replay_module.VALID_GROUPS.items():
        expected = 100.0 * sum(int(r[c]) for r in rows for c in cols) / (len(cols) * len(rows))
        assert float(shown[name]) == pytest.approx(expected, abs=0.05), name
    assert float(shown["roll"]) < 99.0 < float(shown["Fx"])      # the IMU gap shows


def _peak_bytes_reading(path) -> tuple[int, list, LogInfo]:
    info = LogInfo()
    tracemalloc.start()
    try:
        frames = list(read_log(path, ids=set(SENSOR_IDS), info=info))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    return peak, frames, info


@pytest.mark.parametrize("suffix", [".log", ".asc"])
def test_a_huge_line_is_skipped_in_bounded_memory(tmp_path, drive_lines, suffix):
    """A file with a 40 MB line (a sparse file, a file without newlines) is read with a line
    length cap: the line is skipped and counted, the frames after it are read, and memory
    stays at a few chunks, not the line (old: the whole line, ~2x its size, in memory)."""
    log = tmp_path / f"huge{suffix}"
    with open(log, "wb") as fh:
        fh.write(b"\0" * 40_000_000 + b"\n")
        if suffix == ".log":
            fh.writelines(line.encode() for line in drive_lines[:600])
        else:
            fh.write((ASC_HEAD + " 0.010000 1  100             Rx   d 8 00 00 00 00 00 00 00 00"
                      "\n").encode())
    peak, frames, info = _peak_bytes_reading(log)
    assert info.overlong == 1
    assert len(frames) == (360 if suffix == ".log" else 1)
    assert peak < 8_000_000, f"peak {peak / 1e6:.1f} MB while reading"


def test_a_file_with_no_newline_at_all(tmp_path):
    log = tmp_path / "nonl.log"
    with open(log, "wb") as fh:
        fh.truncate(30_000_000)                 # sparse: 30 MB of NUL, no newline
    peak, frames, info = _peak_bytes_reading(log)
    assert frames == [] and info.overlong == 1 and info.lines == 1
    assert peak < 8_000_000


def _drives(drive_lines, n: int) -> str:
    """n drives, 3 s of silence between them: a restart before each but the first."""
    per = len(drive_lines) // n
    out, shift = [], 0.0
    for k in range(n):
        for line in drive_lines[k * per:(k + 1) * per]:
            stamp, rest = line.split(")", 1)
            out.append(f"({float(stamp[1:]) + shift:.6f}){rest}")
        shift += 3.0
    return "".join(out)


def test_a_restart_parses_no_dbc_and_loads_no_config(tmp_path, drive_lines, monkeypatch):
    """A sensor gap used to cost ~28 ms (a fresh Ingest parsed the DBC again) plus a config
    load; the DBC and the configuration are loaded once per replay now."""
    import cantools

    log = tmp_path / "drives.log"
    log.write_text(_drives(drive_lines, 6))
    dbc_loads, config_loads = [], []
    real_load_file = cantools.database.load_file
    monkeypatch.setattr(cantools.database, "load_file",
                        lambda *a, **k: dbc_loads.append(1) or real_load_file(*a, **k))
    import vehcan.config
    import vehcan.estimators.strategy as strategy_module

    real_load_config = vehcan.config.load_config
    counting = lambda *a, **k: config_loads.append(1) or real_load_config(*a, **k)  # noqa: E731
    monkeypatch.setattr(strategy_module, "load_config", counting)
    monkeypatch.setattr(replay_module, "load_config", counting, raising=False)
    r = run_replay(log, tmp_path / "x.csv", jobs=1)
    assert r.restarts == 5
    assert len(dbc_loads) == 1
    assert len(config_loads) <= 1


@pytest.mark.parametrize("jobs", [1, 2])
def test_each_restart_replays_as_a_fresh_estimator_would(tmp_path, drive_lines, jobs):
    """Byte for byte: every drive of a multi-drive log gives the rows it gives alone (a fresh
    process-level replay: new DBC, config, Ingest, Strategy), but for the time column."""
    text = _drives(drive_lines, 5)
    log = tmp_path / "drives.log"
    log.write_text(text)
    r = run_replay(log, tmp_path / "all.csv", jobs=jobs)
    assert r.restarts == 4
    rows = list(csv.reader(open(tmp_path / "all.csv")))[2:]            # after names and units
    lines = text.splitlines(keepends=True)
    per = len(drive_lines) // 5
    expected = []
    for k in range(5):
        alone = tmp_path / f"d{k}.log"
        alone.write_text("".join(lines[k * per:(k + 1) * per]))
        replay(alone, tmp_path / f"d{k}.csv", jobs=1)
        expected += list(csv.reader(open(tmp_path / f"d{k}.csv")))[2:]
    assert len(rows) == len(expected) == r.samples
    assert [row[1:] for row in rows] == [row[1:] for row in expected]
    t0 = [float(row[0]) for row in rows]
    assert all(b > a for a, b in zip(t0, t0[1:]))


def test_replay_keeps_the_frame_tuple_and_counts_what_it_read(tmp_path, drive_lines):
    log = tmp_path / "drive.log"
    log.write_text("".join(drive_lines[:100]) + "not a frame\n" + "".join(drive_lines[100:200]))
    info = LogInfo()
    frames = list(read_log(log, ids={0x100}, info=info))
    assert all(len(f) == 4 and f[1] == 0x100 and f[3] is False for f in frames)
    assert info.lines == 201 and info.frames == 200 and info.malformed == 1
    assert info.passed == len(frames) == 20
    assert {0x100, 0x101, 0x700} <= info.ids


def test_any_bytes_in_any_format_are_frames_or_a_log_error(tmp_path, drive_lines):
    """Fuzz: random bytes, and a real BLF cut short, under every suffix; reading gives frames or
    a one-line LogError, nothing else (python-can's readers raise struct.error, ValueError,
    BLFParseError, zlib.error, ... on such input)."""
    import can

    rng = random.Random(5)
    blf = tmp_path / "real.blf"
    with can.BLFWriter(str(blf)) as writer:
        for line in drive_lines[:2000]:
            stamp, _, frame = line.split()[:3]
            ident, data = frame.split("#")
            writer.on_message_received(can.Message(timestamp=float(stamp[1:-1]),
                                                   arbitration_id=int(ident, 16),
                                                   data=bytes.fromhex(data), is_extended_id=False))
    real = blf.read_bytes()
    assert len(list(read_log(blf))) == 2000
    samples = [rng.randbytes(rng.randrange(1, 5000)) for _ in range(6)]
    samples += [real[:n] for n in (100, 200, len(real) // 2, len(real) - 7)]
    samples += [real[:150] + rng.randbytes(500)]
    errors = 0
    for k, content in enumerate(samples):
        for suffix in (".log", ".asc", ".csv", ".trc", ".blf"):
            log = tmp_path / f"r{k}{suffix}"
            log.write_bytes(content)
            try:
                for frame in read_log(log):
                    assert len(frame) == 4 and math.isfinite(frame[0])
            except LogError as exc:
                errors += 1
                assert "\n" not in str(exc) and str(log) in str(exc)
    assert errors > 0           # the corrupt BLFs at least are errors, not silence


def test_the_output_is_never_the_log(tmp_path, drive_lines):
    log = tmp_path / "drive.log"
    log.write_text("".join(drive_lines))
    with pytest.raises(ReplayError, match="is the log itself"):
        replay(log, log)
    assert log.read_text() == "".join(drive_lines)


def test_the_line_cap_is_far_above_any_real_line():
    """A CAN FD frame with a 29-bit ID on a 15-character interface is a candump line of ~160."""
    longest = "(1700000000.000000) " + "x" * 15 + " 1FFFFFFF##1" + "AA" * 64 + " R"
    assert 10 * len(longest) < logs.MAX_LINE < logs._CHUNK
