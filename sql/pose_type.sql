-- The pose type: 39 boolean geometric features of one frame, 8 bytes,
-- passed by value. Its I/O functions are written in Rust (src/pose.rs);
-- this block runs first in the extension script so that everything else
-- can use the type.
CREATE TYPE pose;

CREATE FUNCTION pose_in(cstring) RETURNS pose
    AS 'MODULE_PATHNAME', 'pose_in_wrapper' LANGUAGE c IMMUTABLE STRICT PARALLEL SAFE;
CREATE FUNCTION pose_out(pose) RETURNS cstring
    AS 'MODULE_PATHNAME', 'pose_out_wrapper' LANGUAGE c IMMUTABLE STRICT PARALLEL SAFE;
CREATE FUNCTION pose_recv(internal) RETURNS pose
    AS 'MODULE_PATHNAME', 'pose_recv_wrapper' LANGUAGE c IMMUTABLE STRICT PARALLEL SAFE;
CREATE FUNCTION pose_send(pose) RETURNS bytea
    AS 'MODULE_PATHNAME', 'pose_send_wrapper' LANGUAGE c IMMUTABLE STRICT PARALLEL SAFE;

CREATE TYPE pose (
    INPUT = pose_in,
    OUTPUT = pose_out,
    RECEIVE = pose_recv,
    SEND = pose_send,
    INTERNALLENGTH = 8,
    PASSEDBYVALUE,
    ALIGNMENT = double,
    STORAGE = plain
);

COMMENT ON TYPE pose IS 'one frame''s 39 boolean geometric features (F1 leftmost in the text form)';
