"""Tests of the pgmotion Python package against a live cluster
(tests/python/run.sh sets PGMOTION_TEST_DSN, PGMOTION_TEST_BARE_DSN and
PGMOTION_TEST_CORPUS)."""

import os
import random
import shutil
from pathlib import Path

import psycopg
import pytest

import pgmotion
from pgmotion import Pose

DSN = os.environ.get("PGMOTION_TEST_DSN")
BARE_DSN = os.environ.get("PGMOTION_TEST_BARE_DSN")
CORPUS = os.environ.get("PGMOTION_TEST_CORPUS")

needs_db = pytest.mark.skipif(not DSN, reason="PGMOTION_TEST_DSN not set (run tests/python/run.sh)")


@pytest.fixture
def conn():
    with psycopg.connect(DSN) as c:
        pgmotion.register(c)
        yield c


# ---------------------------------------------------------------------------
# Pose, without a database


def test_pose_text_and_bits():
    p = Pose.parse("1" + "0" * 37 + "1")
    assert p.bits == 1 | 1 << 38
    assert p[1] and p[39] and not p[2]
    assert p.features() == [1, 39]
    assert str(p) == "1" + "0" * 37 + "1"
    assert Pose.from_features([1, 39]) == p
    assert p.count() == 2 and p.hamming(Pose()) == 2
    assert len({p, Pose(p.bits)}) == 1


@pytest.mark.parametrize("bad", ["", "1" * 38, "1" * 40, "2" + "0" * 38])
def test_pose_bad_text(bad):
    with pytest.raises(ValueError):
        Pose.parse(bad)


def test_pose_bad_bits():
    with pytest.raises(ValueError):
        Pose(1 << 39)
    with pytest.raises(ValueError):
        Pose(-1)
    with pytest.raises(TypeError):
        Pose("101")  # type: ignore[arg-type]


# ---------------------------------------------------------------------------
# Adapters


@needs_db
def test_register_without_extension_is_a_lookup_error():
    with psycopg.connect(BARE_DSN) as c:
        with pytest.raises(LookupError, match="CREATE EXTENSION pgmotion"):
            pgmotion.register(c)


def random_poses(n, seed):
    rng = random.Random(seed)
    return [Pose(rng.getrandbits(39)) for _ in range(n)] + [Pose(0), Pose((1 << 39) - 1)]


@needs_db
def test_text_and_binary_agree_with_the_server(conn):
    poses = random_poses(200, 1)
    for p in poses:
        # Our text and integer forms are the server's: text form and ::bigint.
        text, bits, back_t, back_b = conn.execute(
            "SELECT %s::pose::text, %s::pose::bigint, %s::text::pose, %s::bigint::pose",
            (p, p, str(p), p.bits),
        ).fetchone()
        assert (text, bits, back_t, back_b) == (str(p), p.bits, p, p)
        # Binary parameter in, binary result out.
        got = conn.execute("SELECT %b::pose, %b::pose::text", (p, p), binary=True).fetchone()
        assert got == (p, str(p))


def test_pose_with_a_cue():
    p = Pose.parse("1" + "0" * 38 + "/17")
    assert (p.bits, p.cue, str(p), p.packed) == (1, 17, "1" + "0" * 38 + "/17", 1 | 18 << 39)
    assert Pose.from_packed(p.packed) == p and p != Pose(1) and len({p, Pose(1, 17), Pose(1)}) == 2
    assert p.count() == 1 and p.hamming(Pose(1)) == 0
    for bad in ("1" + "0" * 38 + "/99", "1" + "0" * 38 + "/x", "1" + "0" * 38 + "/"):
        with pytest.raises(ValueError):
            Pose.parse(bad)
    with pytest.raises(ValueError):
        Pose(1, 99)
    with pytest.raises(ValueError):
        Pose.from_packed(1 << 46)


@needs_db
def test_cued_poses_travel_both_ways(conn):
    poses = [Pose(b, c) for b, c in zip((1, 5, 1 << 38, 0), (0, 17, 98, None))]
    for binary in (False, True):
        row = conn.execute(
            "SELECT %s::pose[], ARRAY(SELECT p::bigint FROM unnest(%s::pose[]) p), ARRAY(SELECT p::text FROM unnest(%s::pose[]) p)",
            (poses, poses, poses),
            binary=binary,
        ).fetchone()
        assert row == (poses, [p.packed for p in poses], [str(p) for p in poses]), binary


@needs_db
def test_pose_arrays_text_and_binary(conn):
    poses = random_poses(500, 2)
    for fmt, binary in (("%t", False), ("%b", True), ("%s", False)):
        row = conn.execute(
            f"SELECT {fmt}::pose[], cardinality({fmt}::pose[]), pg_typeof({fmt})::text",
            (poses, poses, poses),
            binary=binary,
        ).fetchone()
        assert row == (poses, len(poses), "pose[]"), fmt
    # An array with a NULL element comes back with None in it.
    row = conn.execute("SELECT ARRAY[%s::pose, NULL]", (poses[0],), binary=True).fetchone()
    assert row[0] == [poses[0], None]
    # The server's functions see the same features we do.
    p = poses[0]
    assert conn.execute("SELECT pose_count(%s), %s <~> %s", (p, p, poses[1])).fetchone() == (
        p.count(),
        p.hamming(poses[1]),
    )
    for n in (1, 20, 39):
        assert conn.execute("SELECT pose_feature(%s, %s)", (p, n)).fetchone()[0] == p[n]


@needs_db
def test_bad_binary_is_a_server_error(conn):
    # Two bytes sent as a binary pose parameter (below the adapters).
    oid = conn.execute("SELECT 'pose'::regtype::oid").fetchone()[0]
    res = conn.pgconn.exec_params(b"SELECT $1", [b"\x00\x01"], [oid], [1])
    assert res.error_field(psycopg.pq.DiagnosticField.SQLSTATE) == b"22P03"  # invalid_binary_representation
    assert b"binary pose needs 8 bytes, got 2" in res.error_message
    conn.rollback()
    # And a Pose loader refuses a value that is not 8 bytes.
    with pytest.raises(psycopg.DataError):
        pgmotion._PoseBinaryLoader(oid).load(b"\x00" * 7)


# ---------------------------------------------------------------------------
# Loading and search


@pytest.fixture
def corpus(tmp_path):
    if not CORPUS:
        pytest.skip("PGMOTION_TEST_CORPUS not set (run tests/python/run.sh)")
    dst = tmp_path / "corpus"
    shutil.copytree(CORPUS, dst)
    (dst / "broken.bvh").write_bytes(b"HIERARCHY\nROOT Hips\n{\n\x00\xff\xfe binary garbage")
    return dst


@needs_db
def test_load_search_and_join(conn, corpus):
    table = "py_clips"
    conn.execute(f"DROP TABLE IF EXISTS {table}")
    conn.commit()
    report = pgmotion.load_folder(conn, corpus, table=table)
    n_files = len(list(corpus.glob("*.bvh")))
    assert report.loaded == n_files - 1
    assert [p.name for p, _ in report.failed] == ["broken.bvh"]
    assert report.failed[0][1]  # the server's message
    rows, frames, labels = conn.execute(
        f"SELECT count(*), sum(frame_count), count(DISTINCT label) FROM {table}"
    ).fetchone()
    assert rows == report.loaded and frames == report.frames
    n_labels = len({line.split(",")[1] for line in (corpus / "labels.csv").read_text().splitlines()[1:] if line})
    assert labels == n_labels
    # Running again loads nothing new; the bad file is still bad.
    again = pgmotion.load_folder(conn, corpus, table=table)
    assert (again.loaded, again.skipped, len(again.failed)) == (0, report.loaded, 1)

    # poses_from_file is what was stored.
    name, stored, cardinality = conn.execute(
        f"SELECT source_path, poses, frame_count FROM {table} ORDER BY id LIMIT 1"
    ).fetchone()
    poses = pgmotion.poses_from_file(conn, name)
    assert poses == stored and len(poses) == cardinality and all(isinstance(p, Pose) for p in poses)

    conn.execute(f"CREATE INDEX {table}_motion ON {table} USING vocabtree (poses)")
    conn.commit()
    key = conn.execute(f"SELECT min(id) FROM {table}").fetchone()[0]
    by_key = pgmotion.search(conn, key=key, index=f"{table}_motion", limit=None)
    by_poses = pgmotion.search(conn, poses, index=f"{table}_motion", limit=None)
    by_sql = conn.execute(
        "SELECT clip_id, score FROM motion_similar(%s::bigint, %s::regclass) ORDER BY score, clip_id",
        (key, f"{table}_motion"),
    ).fetchall()
    assert [(m.clip_id, m.score) for m in by_key] == [(int(a), float(b)) for a, b in by_sql]
    assert [(m.clip_id, m.score) for m in by_poses] == [(m.clip_id, m.score) for m in by_key]
    assert len(by_key) == rows and by_key[0].clip_id == key

    # The default index (the only one), a limit, and joined columns.
    top = pgmotion.search(conn, key=key, table=table, columns=["name", "label"], limit=5)
    assert [m.clip_id for m in top] == [m.clip_id for m in by_key[:5]]
    for m in top:
        assert (m.columns["name"], m.columns["label"]) == conn.execute(
            f"SELECT name, label FROM {table} WHERE id = %s", (m.clip_id,)
        ).fetchone()

    with pytest.raises(ValueError):
        pgmotion.search(conn)
    with pytest.raises(ValueError):
        pgmotion.search(conn, poses, key=key)
    with pytest.raises(psycopg.errors.NoDataFound):
        pgmotion.search(conn, key=-12345)
    conn.rollback()  # the failed search aborted the transaction

    # locate: an excerpt of a stored clip is found at its place (score 0),
    # as SQL's motion_locate gives it, with joined columns.
    clip_poses = conn.execute(f"SELECT poses FROM {table} WHERE id = %s", (key,)).fetchone()[0]
    a = len(clip_poses) // 4
    excerpt = clip_poses[a : a + 30]
    found = pgmotion.locate(conn, excerpt, index=f"{table}_motion", k=1000, table=table, columns=["name"])
    by_sql = conn.execute(
        "SELECT clip_id, start_frame, end_frame, score FROM motion_locate(%s::pose[], %s::regclass, k => 1000)",
        (excerpt, f"{table}_motion"),
    ).fetchall()
    assert [(m.clip_id, m.start_frame, m.end_frame, m.score) for m in found] == [tuple(r) for r in by_sql]
    assert found[0].score == 0.0
    assert any(m.clip_id == key and m.start_frame <= a + 30 and m.end_frame >= a + 1 and m.score == 0.0 for m in found)
    assert all(30 // 2 <= m.end_frame - m.start_frame + 1 <= 60 for m in found)
    assert all(m.columns["name"] for m in found)
    with pytest.raises(psycopg.errors.InvalidParameterValue):
        pgmotion.locate(conn, excerpt, index=f"{table}_motion", k=0)
    conn.rollback()

    # features: a second index over the upper body, picked from the table
    # by its set, gives what SQL's features => gives; the table alone still
    # stands for its whole-body index.
    conn.execute(f"CREATE INDEX {table}_upper ON {table} USING vocabtree (poses) WITH (features = 'upper_body')")
    conn.commit()
    upper = pgmotion.search(conn, key=key, index=table, features="upper_body", limit=None)
    by_sql = conn.execute(
        "SELECT clip_id, score FROM motion_similar(%s::bigint, %s::regclass) ORDER BY score, clip_id",
        (key, f"{table}_upper"),
    ).fetchall()
    assert [(m.clip_id, m.score) for m in upper] == [(int(a), float(b)) for a, b in by_sql]
    whole = pgmotion.search(conn, key=key, index=table, limit=None)
    assert [(m.clip_id, m.score) for m in whole] == [(m.clip_id, m.score) for m in by_key]
    found_upper = pgmotion.locate(conn, excerpt, index=table, k=5, features="upper_body")
    by_sql = conn.execute(
        "SELECT clip_id, start_frame, end_frame, score FROM motion_locate(%s::pose[], %s::regclass, k => 5)",
        (excerpt, f"{table}_upper"),
    ).fetchall()
    assert [(m.clip_id, m.start_frame, m.end_frame, m.score) for m in found_upper] == [tuple(r) for r in by_sql]
    with pytest.raises(psycopg.errors.UndefinedObject):
        pgmotion.search(conn, key=key, index=table, features="legs")
    conn.rollback()
