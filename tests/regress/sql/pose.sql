-- The pose type: storage, text and binary forms, casts, operators,
-- functions, operator classes, and every error message.
CREATE EXTENSION pgmotion;

-- Fixed length, passed by value.
SELECT typlen, typbyval, typalign, typstorage FROM pg_type WHERE typname = 'pose';

-- Text form: 39 characters, F1 leftmost.
SELECT '101000000000000000000000000000000000001'::pose;
SELECT '  000000000000000000000000000000000000000  '::pose AS surrounding_space_is_trimmed;
SELECT '1'::pose;
SELECT '1010000000000000000000000000000000000011'::pose;
SELECT ''::pose;
SELECT '10100000000000000000000000000000000000x'::pose;
SELECT '201000000000000000000000000000000000000'::pose;
SELECT '10100000000000000000000000000000000000é'::pose;
SELECT NULL::pose IS NULL AS null_is_null;

-- pose[] arrays.
SELECT ARRAY['100000000000000000000000000000000000000',
             '010000000000000000000000000000000000000']::pose[] AS arr;
SELECT array_length(ARRAY['100000000000000000000000000000000000000'::pose, NULL], 1),
       (ARRAY['100000000000000000000000000000000000000'::pose, NULL])[2] IS NULL AS second_null;
SELECT unnest('{110000000000000000000000000000000000000,001000000000000000000000000000000000000}'::pose[]);

-- Casts to and from bit(39), both ways, F1 leftmost in both.
SELECT '110000000000000000000000000000000000001'::pose::bit(39);
SELECT B'110000000000000000000000000000000000001'::pose;
SELECT B'1100'::pose;
SELECT B'1100'::varbit::pose;
SELECT ('110000000000000000000000000000000000001'::pose::bit(39))::pose = '110000000000000000000000000000000000001'::pose AS round_trip;
SELECT NULL::bit(39)::pose IS NULL AS null_cast;

-- Casts to and from bigint: bit i-1 holds F_i.
SELECT '100000000000000000000000000000000000000'::pose::bigint AS f1_is_1,
       '000000000000000000000000000000000000001'::pose::bigint AS f39_is_2_pow_38;
SELECT 5::bigint::pose;
SELECT (549755813887)::bigint::pose AS all_set;
SELECT (549755813888)::bigint::pose AS cue_0;  -- bit 39 up: a motion cue + 1 (tests/regress/sql/enhanced.sql)
SELECT (70368744177664)::bigint::pose;
SELECT (-1)::bigint::pose;

-- Binary send/receive.
SELECT pose_send('101000000000000000000000000000000000001');
SELECT encode(pose_send(p), 'hex') FROM (VALUES ('111111111111111111111111111111111111111'::pose)) v(p);
-- Receive goes through COPY's binary format.
CREATE TABLE pose_copy (p pose, ps pose[]);
INSERT INTO pose_copy VALUES ('101000000000000000000000000000000000001', '{110000000000000000000000000000000000000,000000000000000000000000000000000000011}'), (NULL, NULL);
COPY pose_copy TO '/tmp/pgmotion_regress_pose.bin' (FORMAT binary);
CREATE TABLE pose_copy2 (LIKE pose_copy);
COPY pose_copy2 FROM '/tmp/pgmotion_regress_pose.bin' (FORMAT binary);
SELECT * FROM pose_copy2;
SELECT count(*) AS same FROM pose_copy a JOIN pose_copy2 b ON a.p = b.p AND a.ps = b.ps;
-- A binary int8 with bits above the features and the cue is refused.
COPY (SELECT 70368744177664::bigint) TO '/tmp/pgmotion_regress_pose.bin' (FORMAT binary);
COPY pose_copy2 (p) FROM '/tmp/pgmotion_regress_pose.bin' (FORMAT binary);
DROP TABLE pose_copy, pose_copy2;

-- Operators.
SELECT '110000000000000000000000000000000000000'::pose <~> '011000000000000000000000000000000000000'::pose AS hamming_2,
       '110000000000000000000000000000000000000'::pose <~> '110000000000000000000000000000000000000'::pose AS hamming_0,
       '000000000000000000000000000000000000000'::pose <~> '111111111111111111111111111111111111111'::pose AS hamming_39;
SELECT '110000000000000000000000000000000000000'::pose # '011000000000000000000000000000000000000'::pose AS xor,
       '110000000000000000000000000000000000000'::pose & '011000000000000000000000000000000000000'::pose AS and_,
       '110000000000000000000000000000000000000'::pose | '011000000000000000000000000000000000000'::pose AS or_;
SELECT ~'110000000000000000000000000000000000000'::pose AS complement,
       ~(~'110000000000000000000000000000000000000'::pose) AS double_complement;
SELECT '110000000000000000000000000000000000000'::pose = '110000000000000000000000000000000000000'::pose AS eq_t,
       '110000000000000000000000000000000000000'::pose = '010000000000000000000000000000000000000'::pose AS eq_f,
       '110000000000000000000000000000000000000'::pose <> '010000000000000000000000000000000000000'::pose AS ne_t;
-- Ordering is that of bit(39): F1 is the most significant.
SELECT '100000000000000000000000000000000000000'::pose > '011111111111111111111111111111111111111'::pose AS gt,
       '010000000000000000000000000000000000000'::pose < '100000000000000000000000000000000000000'::pose AS lt,
       '010000000000000000000000000000000000000'::pose <= '010000000000000000000000000000000000000'::pose AS le,
       '010000000000000000000000000000000000000'::pose >= '100000000000000000000000000000000000000'::pose AS ge;
SELECT '110000000000000000000000000000000000000'::pose <~> NULL IS NULL AS strict;

-- Operators agree with the bit(39) built-ins on a deterministic sample.
WITH r AS (
  SELECT ((i * 2654435761) % 549755813888)::bigint::bit(39) AS a,
         ((i * 40503 + 12345) % 549755813888)::bigint::bit(39) AS b
  FROM generate_series(1, 5000) i)
SELECT count(*) AS pairs,
       count(*) FILTER (WHERE (a::pose <~> b::pose) = bit_count(a # b)) AS hamming_ok,
       count(*) FILTER (WHERE (a::pose # b::pose)::bit(39) = (a # b)
                          AND (a::pose & b::pose)::bit(39) = (a & b)
                          AND (a::pose | b::pose)::bit(39) = (a | b)
                          AND (~a::pose)::bit(39) = ~a) AS bitwise_ok,
       count(*) FILTER (WHERE (a::pose < b::pose) = (a < b)
                          AND (a::pose = b::pose) = (a = b)) AS order_ok
FROM r;

-- Functions.
SELECT pose_count('101000000000000000000000000000000000001');
SELECT pose_feature('101000000000000000000000000000000000001', 1) AS f1,
       pose_feature('101000000000000000000000000000000000001', 2) AS f2,
       pose_feature('101000000000000000000000000000000000001', 39) AS f39;
SELECT pose_feature('101000000000000000000000000000000000001', 0);
SELECT pose_feature('101000000000000000000000000000000000001', 40);
SELECT pose_features('101000000000000000000000000000000000001');
SELECT pose_features('000000000000000000000000000000000000000');
SELECT pose_from_features(ARRAY['rhand_forward', 'rhand_above_neck', 'root_fast']);
SELECT pose_from_features(ARRAY[]::text[]);
SELECT pose_from_features(ARRAY['rhand_forward', 'no_such_feature']);
SELECT pose_from_features(ARRAY['rhand_forward', NULL]);
SELECT pose_count(NULL) IS NULL AS c, pose_feature(NULL, 1) IS NULL AS f, pose_feature('101000000000000000000000000000000000001', NULL) IS NULL AS n,
       pose_features(NULL) IS NULL AS fs, pose_from_features(NULL) IS NULL AS ff;
SELECT count(*) AS inverse_ok FROM pose_feature_names() f
  WHERE pose_from_features(ARRAY[f.name]) = (B'1' || repeat('0', 38)::bit(38) >> (f.n - 1))::pose
    AND pose_features(pose_from_features(ARRAY[f.name])) = ARRAY[f.name];
SELECT * FROM pose_feature_names() WHERE n IN (1, 2, 20, 21, 39);

-- Operator classes: DISTINCT, GROUP BY, ORDER BY, unique and hash indexes,
-- hash and merge joins.
CREATE TABLE poses AS
  SELECT i, ((i % 7) * 1234567)::bigint::pose AS p FROM generate_series(1, 700) i;
SELECT count(DISTINCT p) FROM poses;
SELECT p, count(*) FROM poses GROUP BY p ORDER BY p;
SELECT min(p), max(p),
       min(p)::bit(39) = (SELECT p::bit(39) FROM poses ORDER BY 1 LIMIT 1) AS min_ok,
       max(p)::bit(39) = (SELECT p::bit(39) FROM poses ORDER BY 1 DESC LIMIT 1) AS max_ok
FROM poses;
CREATE TABLE distinct_poses AS SELECT DISTINCT p FROM poses;
CREATE UNIQUE INDEX distinct_poses_p ON distinct_poses (p);
INSERT INTO distinct_poses SELECT p FROM distinct_poses LIMIT 1;
CREATE INDEX poses_hash ON poses USING hash (p);
SET enable_seqscan = off;
EXPLAIN (COSTS OFF) SELECT i FROM poses WHERE p = '110000000000000000000000000000000000000';
SELECT count(*) FROM poses WHERE p = (3 * 1234567)::bigint::pose;
RESET enable_seqscan;
SET enable_mergejoin = off; SET enable_nestloop = off;
EXPLAIN (COSTS OFF) SELECT count(*) FROM poses a JOIN distinct_poses b ON a.p = b.p;
SELECT count(*) FROM poses a JOIN distinct_poses b ON a.p = b.p;
RESET enable_mergejoin; SET enable_hashjoin = off;
EXPLAIN (COSTS OFF) SELECT count(*) FROM poses a JOIN distinct_poses b ON a.p = b.p;
SELECT count(*) FROM poses a JOIN distinct_poses b ON a.p = b.p;
RESET enable_hashjoin; RESET enable_nestloop;
DROP TABLE poses, distinct_poses;
