-- One line per member object of extension pgmotion: its identity (as
-- pg_describe_object prints it), a tab, and its definition as the catalogs
-- hold it (function definitions, type I/O functions, operator
-- properties, operator class members, casts, access method handler,
-- tables' columns, views' queries) plus its comment. Sorted, so two
-- databases' outputs can be compared line by line (tests/upgrade/run.sh).
WITH ext AS (SELECT oid FROM pg_extension WHERE extname = 'pgmotion'),
members AS (
  SELECT d.classid, d.objid, d.objsubid
  FROM pg_depend d, ext
  WHERE d.refclassid = 'pg_extension'::regclass AND d.refobjid = ext.oid AND d.deptype = 'e'
),
described AS (
  SELECT m.*, pg_describe_object(m.classid, m.objid, m.objsubid) AS ident,
    CASE m.classid
      WHEN 'pg_proc'::regclass THEN (
        SELECT CASE WHEN p.prokind = 'a' THEN
                 (SELECT format('aggregate sfunc=%s stype=%s combine=%s final=%s sortop=%s',
                                a.aggtransfn::regprocedure, a.aggtranstype::regtype, a.aggcombinefn,
                                a.aggfinalfn, a.aggsortop::regoperator)
                  FROM pg_aggregate a WHERE a.aggfnoid = p.oid)
               ELSE regexp_replace(pg_get_functiondef(p.oid), '\s+', ' ', 'g') END
        FROM pg_proc p WHERE p.oid = m.objid)
      WHEN 'pg_type'::regclass THEN (
        SELECT format('len=%s byval=%s align=%s storage=%s category=%s in=%s out=%s recv=%s send=%s mod_in=%s analyze=%s',
                      t.typlen, t.typbyval, t.typalign, t.typstorage, t.typcategory, t.typinput, t.typoutput,
                      t.typreceive, t.typsend, t.typmodin, t.typanalyze)
        FROM pg_type t WHERE t.oid = m.objid)
      WHEN 'pg_operator'::regclass THEN (
        SELECT format('code=%s result=%s commutator=%s negator=%s restrict=%s join=%s merges=%s hashes=%s',
                      o.oprcode::regprocedure, o.oprresult::regtype, o.oprcom::regoperator,
                      o.oprnegate::regoperator, o.oprrest, o.oprjoin, o.oprcanmerge, o.oprcanhash)
        FROM pg_operator o WHERE o.oid = m.objid)
      WHEN 'pg_opclass'::regclass THEN (
        SELECT format('method=%s type=%s default=%s family=%s', am.amname, c.opcintype::regtype, c.opcdefault,
                      f.opfname)
        FROM pg_opclass c JOIN pg_am am ON am.oid = c.opcmethod JOIN pg_opfamily f ON f.oid = c.opcfamily
        WHERE c.oid = m.objid)
      WHEN 'pg_opfamily'::regclass THEN (
        SELECT format('operators=[%s] functions=[%s]',
          (SELECT string_agg(format('%s:%s:%s:%s', ao.amopstrategy, ao.amopopr::regoperator, ao.amoppurpose,
                                    (SELECT opfname FROM pg_opfamily WHERE oid = ao.amopsortfamily)), ' ' ORDER BY ao.amopstrategy)
           FROM pg_amop ao WHERE ao.amopfamily = m.objid),
          (SELECT string_agg(format('%s:%s', ap.amprocnum, ap.amproc::regprocedure), ' ' ORDER BY ap.amprocnum)
           FROM pg_amproc ap WHERE ap.amprocfamily = m.objid)))
      WHEN 'pg_cast'::regclass THEN (
        SELECT format('function=%s context=%s method=%s', NULLIF(c.castfunc, 0)::regprocedure, c.castcontext,
                      c.castmethod)
        FROM pg_cast c WHERE c.oid = m.objid)
      WHEN 'pg_am'::regclass THEN (
        SELECT format('type=%s handler=%s', a.amtype, a.amhandler::regprocedure) FROM pg_am a WHERE a.oid = m.objid)
      WHEN 'pg_class'::regclass THEN (
        SELECT format('kind=%s columns=[%s]%s', c.relkind,
          (SELECT string_agg(format('%s %s%s%s', a.attname, format_type(a.atttypid, a.atttypmod),
                                    CASE WHEN a.attnotnull THEN ' not null' ELSE '' END,
                                    coalesce(' default ' || pg_get_expr(ad.adbin, ad.adrelid), '')), ', ' ORDER BY a.attnum)
           FROM pg_attribute a LEFT JOIN pg_attrdef ad ON ad.adrelid = a.attrelid AND ad.adnum = a.attnum
           WHERE a.attrelid = c.oid AND a.attnum > 0 AND NOT a.attisdropped),
          CASE WHEN c.relkind IN ('v', 'm') THEN ' query=' || regexp_replace(pg_get_viewdef(c.oid), '\s+', ' ', 'g') ELSE '' END)
        FROM pg_class c WHERE c.oid = m.objid)
      ELSE ''
    END AS definition,
    (SELECT description FROM pg_description de
      WHERE de.classoid = m.classid AND de.objoid = m.objid AND de.objsubid = m.objsubid) AS comment
  FROM members m
)
SELECT ident || E'\t' || coalesce(definition, '') || coalesce(E'\tcomment: ' || comment, '')
FROM described
UNION ALL
-- The extension row itself: its comment and configuration tables (pg_dump).
SELECT 'extension pgmotion' || E'\t' ||
       format('config=%s conditions=%s', coalesce((SELECT array_agg(c::regclass::text ORDER BY c::regclass::text) FROM unnest(e.extconfig) c)::text, '{}'),
              coalesce(e.extcondition::text, '{}'))
       || coalesce(E'\tcomment: ' || obj_description(e.oid, 'pg_extension'), '')
FROM pg_extension e WHERE e.extname = 'pgmotion'
UNION ALL
-- Comments on the table-level columns of member tables.
SELECT pg_describe_object('pg_class'::regclass, de.objoid, de.objsubid) || E'\tcomment: ' || de.description
FROM pg_description de JOIN members m ON m.classid = 'pg_class'::regclass AND m.objid = de.objoid
WHERE de.classoid = 'pg_class'::regclass AND de.objsubid > 0
ORDER BY 1;
