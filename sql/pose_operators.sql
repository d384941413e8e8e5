-- Operators, casts and operator classes of the pose type. The functions
-- they use are defined in src/pose.rs.

CREATE OPERATOR <~> (
    LEFTARG = pose, RIGHTARG = pose, FUNCTION = pose_hamming, COMMUTATOR = <~>
);
COMMENT ON OPERATOR <~> (pose, pose) IS 'Hamming distance: the number of features in which two poses differ';

CREATE OPERATOR # (LEFTARG = pose, RIGHTARG = pose, FUNCTION = pose_xor, COMMUTATOR = #);
CREATE OPERATOR & (LEFTARG = pose, RIGHTARG = pose, FUNCTION = pose_and, COMMUTATOR = &);
CREATE OPERATOR | (LEFTARG = pose, RIGHTARG = pose, FUNCTION = pose_or, COMMUTATOR = |);
CREATE OPERATOR ~ (RIGHTARG = pose, FUNCTION = pose_not);

CREATE OPERATOR = (
    LEFTARG = pose, RIGHTARG = pose, FUNCTION = pose_eq,
    COMMUTATOR = =, NEGATOR = <>, RESTRICT = eqsel, JOIN = eqjoinsel, HASHES, MERGES
);
CREATE OPERATOR <> (
    LEFTARG = pose, RIGHTARG = pose, FUNCTION = pose_ne,
    COMMUTATOR = <>, NEGATOR = =, RESTRICT = neqsel, JOIN = neqjoinsel
);
CREATE OPERATOR < (
    LEFTARG = pose, RIGHTARG = pose, FUNCTION = pose_lt,
    COMMUTATOR = >, NEGATOR = >=, RESTRICT = scalarltsel, JOIN = scalarltjoinsel
);
CREATE OPERATOR <= (
    LEFTARG = pose, RIGHTARG = pose, FUNCTION = pose_le,
    COMMUTATOR = >=, NEGATOR = >, RESTRICT = scalarlesel, JOIN = scalarlejoinsel
);
CREATE OPERATOR > (
    LEFTARG = pose, RIGHTARG = pose, FUNCTION = pose_gt,
    COMMUTATOR = <, NEGATOR = <=, RESTRICT = scalargtsel, JOIN = scalargtjoinsel
);
CREATE OPERATOR >= (
    LEFTARG = pose, RIGHTARG = pose, FUNCTION = pose_ge,
    COMMUTATOR = <=, NEGATOR = <, RESTRICT = scalargesel, JOIN = scalargejoinsel
);

-- Poses sort as their bit(39) form does (F1 most significant).
CREATE OPERATOR CLASS pose_ops DEFAULT FOR TYPE pose USING btree AS
    OPERATOR 1 <,
    OPERATOR 2 <=,
    OPERATOR 3 =,
    OPERATOR 4 >=,
    OPERATOR 5 >,
    FUNCTION 1 pose_cmp(pose, pose);

CREATE OPERATOR CLASS pose_hash_ops DEFAULT FOR TYPE pose USING hash AS
    OPERATOR 1 =,
    FUNCTION 1 pose_hash(pose),
    FUNCTION 2 pose_hash_extended(pose, bigint);

CREATE AGGREGATE min(pose) (SFUNC = pose_smaller, STYPE = pose, SORTOP = <, COMBINEFUNC = pose_smaller, PARALLEL = SAFE);
CREATE AGGREGATE max(pose) (SFUNC = pose_larger, STYPE = pose, SORTOP = >, COMBINEFUNC = pose_larger, PARALLEL = SAFE);

-- Bit orders (README, "Bit order of every form and cast"): the bit(39) form
-- has F1 leftmost, as the text form; the bigint is the packed value the
-- type stores and sends in binary, with F_i in the bit of value 2^(i-1)
-- (F1 least significant). So p::bigint <> p::bit(39)::bigint in general:
-- PostgreSQL's own bit -> bigint cast reads the leftmost bit as the most
-- significant. Changes here go into the next upgrade script too.
CREATE CAST (pose AS bit) WITH FUNCTION pose_to_bit(pose);
CREATE CAST (bit AS pose) WITH FUNCTION pose_from_bit(bit);
CREATE CAST (pose AS bigint) WITH FUNCTION pose_to_int8(pose);
CREATE CAST (bigint AS pose) WITH FUNCTION pose_from_int8(bigint);
COMMENT ON CAST (pose AS bit) IS 'bit(39), F1 leftmost (as the text form)';
COMMENT ON CAST (bit AS pose) IS 'from bit(39), F1 leftmost; another length is an error';
COMMENT ON CAST (pose AS bigint) IS 'the packed value: F_i is the bit of value 2^(i-1), F1 least significant (unlike pose::bit(39)::bigint)';
COMMENT ON CAST (bigint AS pose) IS 'from the packed value: F_i is the bit of value 2^(i-1) (0 .. 2^39-1), and a motion cue code + 1 in bits 39-45';
