"""A campaign's directory: one JSON per finished case, written as each result arrives (so an
interrupted campaign keeps what it has and ``--resume`` picks up there), and the tables built from
them: one row per case, Parquet and CSV.

    DIR/cases/<case id>.json   {"case": what rebuilds it, "row": its scores, flags and error}
    DIR/results.parquet, DIR/results.csv
    DIR/campaign.json          what ran: SPEC, code version, vocabulary, counts, wall time
    DIR/spec.toml              the SPEC as given
"""
from __future__ import annotations

import json
import os
from pathlib import Path

from .case import Case
from .errors import CampaignError

CASES = "cases"


def case_path(out: Path, cid: str) -> Path:
    return out / CASES / f"{cid}.json"


#: what a scored row holds besides its error text (a failed case's row needs only the error)
SCORED_KEYS = ("nrms_Vx", "mass_error_percent", "cpu_s")


def _write_atomic(path: Path, text: str) -> None:
    """``text`` in ``path``, whole or not at all, also across a power cut: the temporary file's
    data reaches the disk (fsync) before the rename, and the rename itself (fsync of the
    directory) before this returns; otherwise a crash can leave a renamed but empty file."""
    tmp = path.with_name(path.name + ".tmp")
    try:
        with open(tmp, "w") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
        _fsync_dir(path.parent)
    except OSError as exc:
        raise CampaignError(f"cannot write {path}: {exc.strerror}") from None


def _fsync_dir(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def prepare(out: Path) -> None:
    try:
        (out / CASES).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CampaignError(f"cannot create {out / CASES}: {exc.strerror}") from None


def save_case(out: Path, case: Case, row: dict) -> None:
    doc = {"case": case.manifest(), "row": row}
    _write_atomic(case_path(out, case.case_id), json.dumps(doc, indent=1) + "\n")


def load_case(out: Path, cid: str) -> dict:
    path = case_path(out, cid)
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise CampaignError(f"no case {cid} in {out} (no {path})") from None
    except (OSError, ValueError) as exc:
        raise CampaignError(f"cannot read {path}: {exc}") from None


def case_problem(path: Path) -> str:
    """'' if ``path`` holds a case's result (its case and a row that scored, or failed with an
    error text), else what is wrong with it: empty, not JSON, or without the scored fields."""
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        return f"unreadable ({getattr(exc, 'strerror', None) or exc})"
    if not text.strip():
        return "empty"
    try:
        doc = json.loads(text)
    except ValueError:
        return "not valid JSON"
    row = doc.get("row") if isinstance(doc, dict) else None
    if not isinstance(doc, dict) or not isinstance(doc.get("case"), dict) or not isinstance(row, dict):
        return "no case and row"
    if not isinstance(row.get("error"), str):
        return "no error field"
    if not row["error"]:
        missing = [k for k in SCORED_KEYS if k not in row]
        if missing:
            return f"no {', '.join(missing)}"
    return ""


def scan(out: Path) -> tuple[set[str], dict[str, str]]:
    """The ids of the cases whose result is in DIR, and the case files that hold none (id -> what
    is wrong: empty, not JSON, unscored), which a resumed campaign runs again."""
    folder = out / CASES
    if not folder.is_dir():
        return set(), {}
    good, bad = set(), {}
    for p in sorted(folder.glob("*.json")):
        why = case_problem(p)
        if why:
            bad[p.stem] = why
        else:
            good.add(p.stem)
    return good, bad


def stored_ids(out: Path) -> set[str]:
    """Ids of the cases whose result is in DIR (a file that is empty, not JSON or unscored is
    none: `scan`)."""
    return scan(out)[0]


def write_text(path: Path, text: str) -> None:
    _write_atomic(path, text)


def write_json(path: Path, doc: dict) -> None:
    _write_atomic(path, json.dumps(doc, indent=2, default=str) + "\n")


def table(out: Path, cases: list[Case]):
    """One row per case of ``cases`` whose result is stored, in their order: case id, label,
    family, seed, bus, the names of the parameters the SPEC set (``spec_params``), the scenario's
    parameters as ``p_<name>`` (all of them, as its ``describe()``), then the row (scores, flags,
    CPU seconds, error)."""
    import pandas as pd

    have = stored_ids(out)
    rows = []
    for case in cases:
        if case.case_id not in have:
            continue
        row = load_case(out, case.case_id)["row"]
        head = {"case_id": case.case_id, "label": case.label, "family": case.family,
                "seed": case.seed, "bus": case.bus,
                "spec_params": " ".join(k for k, _ in case.params)}   # what the SPEC set
        head.update({f"p_{k}": v for k, v in case.describe().items()})
        rows.append({**head, **{k: v for k, v in row.items() if k != "case_id"}})
    head = ["case_id", "label", "family", "seed", "bus", "spec_params"]
    params = list(dict.fromkeys(k for r in rows for k in r if k.startswith("p_")))
    rest = list(dict.fromkeys(k for r in rows for k in r if k not in head and not k.startswith("p_")))
    df = pd.DataFrame(rows, columns=head + params + rest)
    if len(df) and "abs_tc_active" in df:
        df["abs_tc_active"] = df["abs_tc_active"].astype("boolean")
    if len(df) and "error" in df:
        df["error"] = df["error"].fillna("")
    return df


def write_tables(out: Path, df) -> list[Path]:
    paths = [out / "results.parquet", out / "results.csv"]
    try:
        df.to_parquet(paths[0], index=False)
        df.to_csv(paths[1], index=False, float_format="%.6g")
    except OSError as exc:
        raise CampaignError(f"cannot write the tables in {out}: {exc.strerror}") from None
    except (ValueError, OverflowError, TypeError) as exc:    # a value Parquet cannot hold
        raise CampaignError(f"cannot write {paths[0]}: {' '.join(str(exc).split())[:300]}") from None
    return paths
