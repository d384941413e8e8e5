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

CREATE CAST (pose AS bit) WITH FUNCTION pose_to_bit(pose);
CREATE CAST (bit AS pose) WITH FUNCTION pose_from_bit(bit);
-- The packed integer: bit i-1 holds feature F_i (F1 is the least significant
-- bit, unlike the bit(39) form where F1 is leftmost).
CREATE CAST (pose AS bigint) WITH FUNCTION pose_to_int8(pose);
CREATE CAST (bigint AS pose) WITH FUNCTION pose_from_int8(bigint);
