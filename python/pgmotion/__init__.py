"""Python client for the pgmotion PostgreSQL extension (psycopg 3).

* :class:`Pose`: one frame's 39 boolean features, as the SQL type ``pose``.
* :func:`register`: adapters so that ``pose`` and ``pose[]`` travel as
  :class:`Pose` and ``list[Pose]``, in text and binary form.
* :func:`load_folder`: loads a folder of ``.bvh`` / ``.amc`` files into a
  table (the table ``pgmotion load`` creates); the server computes the poses
  from the file bytes sent as parameters.
* :func:`poses_from_file`: the poses of one file, computed by the server.
* :func:`search`: ``motion_similar`` by poses or by clip key, optionally
  joined with columns of a metadata table.
* :func:`locate`: ``motion_locate``, the best intervals (frames) of the
  index's clips for a short query, optionally joined the same way.

Bit order: feature F_i is ``Pose.bits`` bit ``i - 1`` (F1 is the least
significant bit), as in the SQL cast ``pose::bigint`` and the binary wire
format (an int8, big-endian). The text form is 39 characters ``0``/``1``
with F1 first, as in ``pose::bit(39)``.
"""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, Iterable, List, Optional, Sequence, Tuple, Union

import psycopg
from psycopg import sql
from psycopg.adapt import Dumper, Loader
from psycopg.pq import Format
from psycopg.types import TypeInfo

__all__ = [
    "FEATURE_COUNT",
    "Pose",
    "register",
    "poses_from_file",
    "load_folder",
    "LoadReport",
    "search",
    "Match",
]
__version__ = "0.2.0"

#: Number of features in a pose.
FEATURE_COUNT = 39
_MASK = (1 << FEATURE_COUNT) - 1
#: Number of motion cue codes (``motion_cued_poses_from_bvh``): 0 … 98.
CUE_CODES = 99


class Pose:
    """One frame's 39 boolean geometric features.

    ``Pose(bits)`` takes the packed integer (bit ``i - 1`` = feature F_i);
    :meth:`parse` takes the 39-character text form (F1 first).
    Poses are immutable and hashable; ``p[n]`` is feature ``n`` (1 … 39).
    A pose may carry its frame's motion cue (``cue``, 0 … 98, or ``None``),
    which the SQL type keeps for the enhanced scoring: text form
    ``…0101/17``; on the wire the code + 1 sits in bits 39 to 45. The cue
    counts in ``==`` and ``hash``, not in the feature methods.
    """

    __slots__ = ("_bits", "_cue")

    def __init__(self, bits: int = 0, cue: Optional[int] = None) -> None:
        if not isinstance(bits, int) or isinstance(bits, bool):
            raise TypeError(f"Pose bits must be an int, not {type(bits).__name__}")
        if bits < 0 or bits > _MASK:
            raise ValueError(f"Pose bits out of range: {bits} (0 … 2^39 - 1)")
        if cue is not None and (not isinstance(cue, int) or isinstance(cue, bool) or not 0 <= cue < CUE_CODES):
            raise ValueError(f"Pose cue out of range: {cue!r} (0 … {CUE_CODES - 1} or None)")
        self._bits = bits
        self._cue = cue

    @classmethod
    def from_packed(cls, value: int) -> "Pose":
        """The pose of the stored value (``pose::bigint``, the binary form):
        features in bits 0 … 38, the cue code + 1 (0: none) above them."""
        cue = value >> FEATURE_COUNT
        if value < 0 or cue > CUE_CODES:
            raise ValueError(f"pose value out of range: {value}")
        return cls(value & _MASK, cue - 1 if cue else None)

    @property
    def packed(self) -> int:
        """The stored value: :attr:`bits` and the cue code + 1 above them."""
        return self._bits | ((self._cue + 1) << FEATURE_COUNT if self._cue is not None else 0)

    @property
    def cue(self) -> Optional[int]:
        """The frame's motion cue code, or ``None``."""
        return self._cue

    @classmethod
    def parse(cls, text: str) -> "Pose":
        """The pose of a text form: 39 characters ``0``/``1``, F1 first,
        optionally ``/`` and a cue code."""
        t, _, c = text.strip().partition("/")
        t = t.strip()
        cue = None
        if _:
            if not c.strip().isdigit() or int(c) >= CUE_CODES:
                raise ValueError(f"pose text: the cue after '/' must be a code from 0 to {CUE_CODES - 1}, got {c.strip()!r}")
            cue = int(c)
        if len(t) != FEATURE_COUNT:
            raise ValueError(f"pose text must be {FEATURE_COUNT} characters of 0 and 1, got {len(t)}")
        bits = 0
        for i, ch in enumerate(t):
            if ch == "1":
                bits |= 1 << i
            elif ch != "0":
                raise ValueError(f"pose text: character {i + 1} is {ch!r}, expected 0 or 1")
        return cls(bits, cue)

    @classmethod
    def from_features(cls, numbers: Iterable[int]) -> "Pose":
        """The pose with exactly these features (1-based numbers) set."""
        bits = 0
        for n in numbers:
            if not 1 <= n <= FEATURE_COUNT:
                raise ValueError(f"no feature number {n} (1 … {FEATURE_COUNT})")
            bits |= 1 << (n - 1)
        return cls(bits)

    @property
    def bits(self) -> int:
        """The packed integer: bit ``i - 1`` holds F_i (as ``pose::bigint``)."""
        return self._bits

    def __getitem__(self, n: int) -> bool:
        if not 1 <= n <= FEATURE_COUNT:
            raise IndexError(f"no feature number {n} (1 … {FEATURE_COUNT})")
        return bool(self._bits >> (n - 1) & 1)

    def features(self) -> List[int]:
        """The numbers (1-based) of the features set, ascending."""
        return [n for n in range(1, FEATURE_COUNT + 1) if self[n]]

    def count(self) -> int:
        """Number of features set (SQL ``pose_count``)."""
        return bin(self._bits).count("1")

    def hamming(self, other: "Pose") -> int:
        """Number of features in which two poses differ (SQL ``<~>``)."""
        return bin(self._bits ^ other._bits).count("1")

    def __str__(self) -> str:
        text = "".join("1" if self._bits >> i & 1 else "0" for i in range(FEATURE_COUNT))
        return text if self._cue is None else f"{text}/{self._cue}"

    def __repr__(self) -> str:
        return f"Pose('{self}')"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Pose) and other._bits == self._bits and other._cue == self._cue

    def __hash__(self) -> int:
        if self._cue is None:
            return hash(("pgmotion.Pose", self._bits))
        return hash(("pgmotion.Pose", self._bits, self._cue))


# ---------------------------------------------------------------------------
# psycopg adapters


class _PoseTextDumper(Dumper):
    format = Format.TEXT

    def dump(self, obj: Pose) -> bytes:
        return str(obj).encode("ascii")


class _PoseBinaryDumper(Dumper):
    format = Format.BINARY

    def dump(self, obj: Pose) -> bytes:
        return obj.packed.to_bytes(8, "big")


class _PoseTextLoader(Loader):
    format = Format.TEXT

    def load(self, data: Any) -> Pose:
        return Pose.parse(bytes(data).decode("ascii"))


class _PoseBinaryLoader(Loader):
    format = Format.BINARY

    def load(self, data: Any) -> Pose:
        b = bytes(data)
        if len(b) != 8:
            raise psycopg.DataError(f"binary pose needs 8 bytes, got {len(b)}")
        try:
            return Pose.from_packed(int.from_bytes(b, "big"))
        except ValueError as e:
            raise psycopg.DataError(str(e)) from e


def register(context: Union[psycopg.Connection, psycopg.Cursor]) -> TypeInfo:
    """Registers ``pose`` and ``pose[]`` adapters on a connection or cursor.

    After it, :class:`Pose` parameters are sent as ``pose`` (lists of them
    as ``pose[]``), in text with ``%s``/``%t`` and binary with ``%b``, and
    ``pose`` / ``pose[]`` results come back as :class:`Pose` / ``list[Pose]``
    from text and binary cursors. The type is looked up through the
    connection's ``search_path``; raises :class:`LookupError` when the
    extension is not installed there.
    """
    conn = context if isinstance(context, psycopg.Connection) else context.connection
    info = TypeInfo.fetch(conn, "pose")
    if info is None:
        raise LookupError("type pose not found: CREATE EXTENSION pgmotion (or fix search_path)")
    info.register(context)
    adapters = context.adapters
    text_dumper = type("PoseTextDumper", (_PoseTextDumper,), {"oid": info.oid})
    binary_dumper = type("PoseBinaryDumper", (_PoseBinaryDumper,), {"oid": info.oid})
    adapters.register_dumper(Pose, binary_dumper)
    adapters.register_dumper(Pose, text_dumper)  # the last one is what %s picks
    adapters.register_loader(info.oid, _PoseTextLoader)
    adapters.register_loader(info.oid, _PoseBinaryLoader)
    return info


# ---------------------------------------------------------------------------
# Loading


def _table_ident(table: str) -> sql.Composable:
    parts = table.split(".")
    if not 1 <= len(parts) <= 2 or any(not p for p in parts):
        raise ValueError(f"bad table name {table!r} (name or schema.name)")
    return sql.SQL(".").join(sql.Identifier(p) for p in parts)


def _is(path: Path, ext: str) -> bool:
    return path.suffix.lower() == "." + ext


def _find_asf(amc: Path, asfs: Sequence[Path]) -> Optional[Path]:
    """The ASF of an AMC: the longest file-stem prefix of the AMC's stem among
    ``asfs`` (HDM05's ``HDM_bd_…`` → ``HDM_bd.asf``), else the only ``.asf``
    beside it; as ``pgmotion load`` picks it."""
    stem = amc.stem.lower()
    best = max((a for a in asfs if a.stem and stem.startswith(a.stem.lower())), key=lambda a: len(a.stem), default=None)
    if best is not None:
        return best
    beside = [a for a in asfs if a.parent == amc.parent]
    return beside[0] if len(beside) == 1 else None


def poses_from_file(conn: psycopg.Connection, path: Union[str, os.PathLike], skeleton: Optional[Union[str, os.PathLike]] = None) -> List[Pose]:
    """The poses of one motion file, computed by the server from its bytes
    (``motion_poses_from_bvh`` / ``motion_poses_from_amc``; the server never
    reads the file itself). An ``.amc`` needs its ASF ``skeleton``.
    Needs :func:`register` on ``conn``."""
    p = Path(path)
    if _is(p, "amc"):
        if skeleton is None:
            raise ValueError(f"{p}: an AMC file needs its ASF skeleton")
        row = conn.execute(
            "SELECT motion_poses_from_amc(%s::bytea, %s::bytea)", (Path(skeleton).read_bytes(), p.read_bytes())
        ).fetchone()
    else:
        row = conn.execute("SELECT motion_poses_from_bvh(%s::bytea)", (p.read_bytes(),)).fetchone()
    assert row is not None
    return list(row[0])


@dataclass
class LoadReport:
    """What :func:`load_folder` did."""

    loaded: int = 0
    frames: int = 0
    skipped: int = 0
    failed: List[Tuple[Path, str]] = field(default_factory=list)


_CREATE_TABLE = """CREATE TABLE IF NOT EXISTS {t} (
  id bigint GENERATED ALWAYS AS IDENTITY PRIMARY KEY,
  name text,
  label text,
  source_path text UNIQUE,
  frame_rate double precision,
  frame_count integer,
  poses pose[])"""


def load_folder(
    conn: psycopg.Connection,
    folder: Union[str, os.PathLike],
    table: str = "clips",
    labels: Optional[Union[str, os.PathLike]] = None,
) -> LoadReport:
    """Loads every ``.bvh`` and ``.amc`` under ``folder`` (recursively) into
    ``table``, creating it as ``pgmotion load`` does (``id, name, label,
    source_path, frame_rate, frame_count, poses``).

    Labels come from ``labels`` or ``folder/labels.csv`` when present
    (``file,label`` with a header, paths relative to the CSV). Files whose
    ``source_path`` (canonical absolute path) is already in the table are
    skipped, so a second run adds nothing. Each file is one savepoint: a bad
    file is reported in :attr:`LoadReport.failed` with the server's error
    and the others are loaded. Commits at the end.
    """
    root = Path(folder)
    if not root.is_dir():
        raise NotADirectoryError(f"{root}: not a folder")
    t = _table_ident(table)
    known: Dict[str, str] = {}
    csv_path = Path(labels) if labels is not None else root / "labels.csv"
    if csv_path.is_file():
        with open(csv_path, newline="", encoding="utf-8", errors="replace") as f:
            for row in csv.DictReader(f):
                name, label = (row.get("file") or "").strip(), (row.get("label") or "").strip()
                if name and label:
                    known[str((csv_path.parent / name).resolve())] = label
    files = sorted(p for p in root.rglob("*") if p.is_file())
    asfs = [p for p in files if _is(p, "asf")]
    report = LoadReport()
    conn.execute(sql.SQL(_CREATE_TABLE).format(t=t))
    present = {r[0] for r in conn.execute(sql.SQL("SELECT source_path FROM {t}").format(t=t))}
    insert = sql.SQL(
        "INSERT INTO {t} (name, label, source_path, frame_rate, frame_count, poses) "
        "SELECT %s, %s, %s, i.frame_rate, cardinality(p.poses), p.poses FROM {info} i, {poses} p RETURNING frame_count"
    )
    for path in files:
        if not (_is(path, "bvh") or _is(path, "amc")):
            continue
        source = str(path.resolve())
        if source in present:
            report.skipped += 1
            continue
        try:
            if _is(path, "amc"):
                asf = _find_asf(path, asfs)
                if asf is None:
                    raise ValueError("no ASF skeleton found for this AMC file")
                args: Tuple[Any, ...] = (asf.read_bytes(), path.read_bytes())
                q = insert.format(
                    t=t,
                    info=sql.SQL("motion_clip_info(%s::bytea, %s::bytea)"),
                    poses=sql.SQL("(SELECT motion_poses_from_amc(%s::bytea, %s::bytea) AS poses)"),
                )
                params = (path.stem, known.get(source), source) + args + args
            else:
                data = path.read_bytes()
                q = insert.format(
                    t=t,
                    info=sql.SQL("motion_clip_info(%s::bytea)"),
                    poses=sql.SQL("(SELECT motion_poses_from_bvh(%s::bytea) AS poses)"),
                )
                params = (path.stem, known.get(source), source, data, data)
            with conn.transaction():
                row = conn.execute(q, params).fetchone()
            report.loaded += 1
            report.frames += int(row[0]) if row and row[0] is not None else 0
        except (psycopg.Error, OSError, ValueError) as e:
            msg = e.diag.message_primary if isinstance(e, psycopg.Error) and e.diag.message_primary else str(e)
            report.failed.append((path, msg))
    conn.commit()
    return report


# ---------------------------------------------------------------------------
# Search


@dataclass
class Match:
    """One search result: the clip's key, its score (lower is more similar)
    and the requested metadata columns."""

    clip_id: int
    score: float
    columns: Dict[str, Any] = field(default_factory=dict)


def search(
    conn: psycopg.Connection,
    poses: Optional[Sequence[Pose]] = None,
    *,
    key: Optional[int] = None,
    index: Optional[str] = None,
    table: Optional[str] = None,
    key_column: str = "id",
    columns: Sequence[str] = (),
    limit: Optional[int] = 10,
    features: Optional[str] = None,
) -> List[Match]:
    """Clips most similar to a query, best first (``motion_similar``).

    Give either ``poses`` (the query clip's poses) or ``key`` (the key of a
    clip in the index's table). ``index`` names the vocabtree index, or a
    table standing for its index (default: the database's only one).
    ``features`` (a set name such as ``"upper_body"``, or a list such as
    ``"F15-F26,F31"``) picks the index over those features (``WITH (features
    = ...)``). With ``table`` and ``columns``, each match
    carries those columns of the row whose ``key_column`` equals its clip
    id (an inner join: rows you cannot see are left out). ``limit=None``
    returns every clip. Parameters are cast explicitly (``pose[]`` /
    ``bigint``), so the overload is never ambiguous.
    """
    if (poses is None) == (key is None):
        raise ValueError("search: give exactly one of poses and key")
    if columns and table is None:
        raise ValueError("search: columns need a table")
    params: List[Any] = []
    if poses is not None:
        query = sql.SQL("%s::pose[]")
        params.append(list(poses))
    else:
        query = sql.SQL("%s::bigint")
        params.append(int(key))  # type: ignore[arg-type]
    call = sql.SQL("motion_similar({q}, %s::regclass, features => %s::text)").format(q=query)
    params += [index, features]
    cols = [sql.SQL("m.clip_id"), sql.SQL("m.score")]
    cols += [sql.SQL("t.{}").format(sql.Identifier(c)) for c in columns]
    stmt = sql.SQL("SELECT {cols} FROM {call} m").format(cols=sql.SQL(", ").join(cols), call=call)
    if table is not None:
        stmt += sql.SQL(" JOIN {t} t ON t.{k} = m.clip_id").format(t=_table_ident(table), k=sql.Identifier(key_column))
    stmt += sql.SQL(" ORDER BY m.score, m.clip_id")
    if limit is not None:
        stmt += sql.SQL(" LIMIT %s")
        params.append(int(limit))
    rows = conn.execute(stmt, params).fetchall()
    return [Match(int(r[0]), float(r[1]), dict(zip(columns, r[2:]))) for r in rows]


@dataclass
class Located:
    """One interval found by :func:`locate`: frames 1-based and inclusive,
    as ``pose[]`` subscripts (``poses[start_frame:end_frame]``)."""

    clip_id: int
    start_frame: int
    end_frame: int
    score: float
    columns: Dict[str, Any] = field(default_factory=dict)


def locate(
    conn: psycopg.Connection,
    poses: Sequence[Pose],
    *,
    index: Optional[str] = None,
    k: int = 10,
    min_length: float = 0.75,
    max_length: float = 1.33,
    table: Optional[str] = None,
    key_column: str = "id",
    columns: Sequence[str] = (),
    features: Optional[str] = None,
    statistics: str = "units",
) -> List[Located]:
    """The best ``k`` intervals of the index's clips for a short query, best
    first (``motion_locate``): each interval is ``min_length`` to
    ``max_length`` times the query's frames long (SQL's defaults, 0.75 and
    1.33), and intervals of one clip never share a frame. ``table``/``columns``
    join each result with that table's row whose ``key_column`` equals its
    clip id, ``features`` picks the index over a feature set, as in
    :func:`search`, and ``statistics`` the weights (``"units"``, SQL's
    default, or ``"clips"``: a whole clip then scores its ``motion_score``).
    """
    if columns and table is None:
        raise ValueError("locate: columns need a table")
    params: List[Any] = [list(poses)]
    call = sql.SQL(
        "motion_locate(%s::pose[], %s::regclass, k => %s, min_length => %s, max_length => %s, features => %s::text,"
        " statistics => %s::text)"
    )
    params += [index, int(k), float(min_length), float(max_length), features, statistics]
    cols = [sql.SQL("m.clip_id"), sql.SQL("m.start_frame"), sql.SQL("m.end_frame"), sql.SQL("m.score")]
    cols += [sql.SQL("t.{}").format(sql.Identifier(c)) for c in columns]
    stmt = sql.SQL("SELECT {cols} FROM {call} WITH ORDINALITY m").format(cols=sql.SQL(", ").join(cols), call=call)
    if table is not None:
        stmt += sql.SQL(" JOIN {t} t ON t.{k} = m.clip_id").format(t=_table_ident(table), k=sql.Identifier(key_column))
    stmt += sql.SQL(" ORDER BY m.ordinality")
    rows = conn.execute(stmt, params).fetchall()
    return [Located(int(r[0]), int(r[1]), int(r[2]), float(r[3]), dict(zip(columns, r[4:]))) for r in rows]
