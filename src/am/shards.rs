//! Shards (issue 16, item 4): partitions of a partitioned table that are
//! postgres_fdw foreign tables on other servers, searched as part of one
//! library ([`super::partitions`]).
//!
//! A shard is asked over its own connection, opened with the **dblink**
//! extension on the partition's foreign server (dblink takes a foreign
//! server's name and its user mapping as a connection string), in two
//! exchanges, each sent to every shard before any answer is read (so the
//! shards work at once):
//!
//! 1. its statistics: `motion_index_statistics(remote table, features)`
//!    (and, for a search by key, `motion_clip_poses(remote table, key)`);
//! 2. after the coordinator has summed every partition's and shard's
//!    statistics: `motion_similar(query, remote table, k, features,
//!    statistics => the sum)`, the shard's best k under the global
//!    statistics, merged with the others into one exact top k.
//!
//! A shard that cannot be reached, or whose search fails, is an ERROR
//! naming the partition and its server: no ranking is returned without
//! every shard (a ranking without one would be wrong, silently). The
//! connections stay open for the session (one per server, named
//! `pgmotion_<server>`); one left mid-exchange by an error, or broken, is
//! opened again on the next search.
//!
//! The shards answer in their own transactions, each with its own
//! snapshot: the coordinator's transaction does not see a shard's
//! uncommitted rows, and two shards' snapshots are not taken at one
//! instant.

use std::cell::RefCell;
use std::collections::HashSet;

use pgrx::prelude::*;
use pgrx::PgSqlErrorCode;

use crate::pose::raise;

/// A foreign partition and where its rows live.
pub struct Shard {
    /// The foreign table's name, qualified.
    pub partition: String,
    /// Its foreign server (of the postgres_fdw wrapper).
    pub server: String,
    /// The remote table, as a quoted, qualified identifier.
    pub remote: String,
}

thread_local! {
    /// The connections left mid-exchange (sent, not fully read): opened
    /// again before their next use.
    static UNFINISHED: RefCell<HashSet<String>> = RefCell::new(HashSet::new());
}

/// An SPI error as an ERROR of `caller`.
fn spi_error(caller: &str, e: pgrx::spi::Error) -> ! {
    raise(PgSqlErrorCode::ERRCODE_INTERNAL_ERROR, format!("{caller}: {e}"))
}

/// A string as an SQL literal.
pub fn literal(s: &str) -> String {
    format!("'{}'", s.replace('\'', "''"))
}

fn quote_ident(s: &str) -> String {
    format!("\"{}\"", s.replace('"', "\"\""))
}

/// The foreign partition `oid` of `parent`: its server and remote table,
/// from the foreign table's options (postgres_fdw's `schema_name` and
/// `table_name`, by default the local ones).
pub fn describe(oid: pg_sys::Oid, parent: &str, caller: &str) -> Shard {
    // SAFETY: catalog lookups (syscache) of an existing foreign table.
    let (schema, table, server, wrapper, options) = unsafe {
        let cstr = |p: *const std::ffi::c_char| {
            if p.is_null() {
                String::new()
            } else {
                std::ffi::CStr::from_ptr(p).to_string_lossy().into_owned()
            }
        };
        let ft = pg_sys::GetForeignTable(oid);
        let srv = pg_sys::GetForeignServer((*ft).serverid);
        let fdw = pg_sys::GetForeignDataWrapper((*srv).fdwid);
        let mut options = Vec::new();
        let list = (*ft).options;
        if !list.is_null() {
            for i in 0..(*list).length as usize {
                let d = (*(*list).elements.add(i)).ptr_value as *mut pg_sys::DefElem;
                options.push((cstr((*d).defname), cstr(pg_sys::defGetString(d))));
            }
        }
        (
            cstr(pg_sys::get_namespace_name(pg_sys::get_rel_namespace(oid))),
            cstr(pg_sys::get_rel_name(oid)),
            cstr((*srv).servername),
            cstr((*fdw).fdwname),
            options,
        )
    };
    let partition = format!("{}.{}", quote_ident(&schema), quote_ident(&table));
    if wrapper != "postgres_fdw" {
        raise(
            PgSqlErrorCode::ERRCODE_FEATURE_NOT_SUPPORTED,
            format!(
                "{caller}: partition {partition} of \"{parent}\" is a foreign table of the {wrapper} wrapper; only postgres_fdw shards can be searched"
            ),
        );
    }
    let option = |name: &str| options.iter().find(|o| o.0 == name).map(|o| o.1.clone());
    let remote = format!(
        "{}.{}",
        quote_ident(&option("schema_name").unwrap_or(schema)),
        quote_ident(&option("table_name").unwrap_or(table))
    );
    Shard {
        partition,
        server,
        remote,
    }
}

thread_local! {
    /// dblink's extension OID and schema, quoted, as last looked up.
    static DBLINK: RefCell<Option<(pg_sys::Oid, String)>> = const { RefCell::new(None) };
}

/// The schema dblink is installed in, quoted; an ERROR saying what to do
/// when it is not.
fn dblink_schema(shard: &Shard, parent: &str, caller: &str) -> String {
    // SAFETY: a catalog lookup by name.
    let ext = unsafe { pg_sys::get_extension_oid(c"dblink".as_ptr(), true) };
    if ext == pg_sys::InvalidOid {
        raise(
            PgSqlErrorCode::ERRCODE_FEATURE_NOT_SUPPORTED,
            format!(
                "{caller}: partition {} of \"{parent}\" is a postgres_fdw shard (server \"{}\"); searching shards needs the dblink extension in this database: CREATE EXTENSION dblink",
                shard.partition, shard.server
            ),
        );
    }
    if let Some(s) = DBLINK.with(|d| d.borrow().as_ref().filter(|d| d.0 == ext).map(|d| d.1.clone())) {
        return s;
    }
    let schema = Spi::get_one_with_args::<String>(
        "SELECT n.nspname::text FROM pg_catalog.pg_extension e
           JOIN pg_catalog.pg_namespace n ON n.oid OPERATOR(pg_catalog.=) e.extnamespace
          WHERE e.oid OPERATOR(pg_catalog.=) $1",
        &[ext.into()],
    )
    .unwrap_or_else(|e| spi_error(caller, e))
    .map(|s| quote_ident(&s))
    .unwrap_or_else(|| spi_error(caller, pgrx::spi::Error::NoTupleTable));
    DBLINK.with(|d| *d.borrow_mut() = Some((ext, schema.clone())));
    schema
}

/// One exchange with every shard: `sql[i]` sent to shard `i`, then every
/// answer read as rows of `columns` (a column definition list) and turned
/// into values by `row`. `between` runs after the queries are sent and
/// before any answer is read (the coordinator's own work, overlapped).
pub fn exchange<T, F, B>(
    shards: &[Shard],
    parent: &str,
    caller: &str,
    sql: &[String],
    columns: &str,
    row: F,
    between: B,
) -> Vec<Vec<T>>
where
    F: Fn(&pgrx::spi::SpiHeapTupleData) -> Result<T, pgrx::spi::Error>,
    B: FnOnce(),
{
    if shards.is_empty() {
        between();
        return Vec::new();
    }
    let dblink = dblink_schema(&shards[0], parent, caller);
    let open: Vec<String> =
        Spi::get_one::<Vec<Option<String>>>(&format!("SELECT coalesce({dblink}.dblink_get_connections(), '{{}}')"))
            .unwrap_or_else(|e| spi_error(caller, e))
            .unwrap_or_default()
            .into_iter()
            .flatten()
            .collect();
    for (s, q) in shards.iter().zip(sql) {
        send(s, &dblink, &open, q, parent, caller);
    }
    between();
    shards
        .iter()
        .map(|s| receive(s, &dblink, columns, &row, parent, caller))
        .collect()
}

fn connection(shard: &Shard) -> String {
    format!("pgmotion_{}", shard.server)
}

/// Runs `f`; an ERROR it raises is raised again as `caller`'s, naming the
/// shard and what was being done.
fn about_shard<R>(shard: &Shard, parent: &str, caller: &str, doing: &str, f: impl FnOnce() -> R) -> R {
    let what = format!(
        "{caller}: shard {} of \"{parent}\" (server \"{}\", table {}) {doing}",
        shard.partition, shard.server, shard.remote
    );
    PgTryBuilder::new(std::panic::AssertUnwindSafe(f))
        .catch_others(|e| {
            let (message, detail) = match &e {
                pg_sys::panic::CaughtError::PostgresError(r) | pg_sys::panic::CaughtError::ErrorReport(r) => {
                    (r.message().to_owned(), r.detail().map(str::to_owned))
                }
                pg_sys::panic::CaughtError::RustPanic { ereport, .. } => (ereport.message().to_owned(), None),
            };
            let detail = detail.map(|d| format!(" ({d})")).unwrap_or_default();
            raise(
                PgSqlErrorCode::ERRCODE_CONNECTION_FAILURE,
                format!("{what}: {message}{detail}; no ranking is returned without every shard"),
            )
        })
        .execute()
}

/// Sends `sql` to the shard over its session connection (`open`: the
/// session's dblink connections), opening it (again) when it is not open, was left mid-exchange, or is broken.
fn send(shard: &Shard, dblink: &str, open: &[String], sql: &str, parent: &str, caller: &str) {
    let name = connection(shard);
    let unfinished = UNFINISHED.with(|u| u.borrow().contains(&name));
    let open = open.contains(&name);
    let connect = || {
        about_shard(shard, parent, caller, "cannot be reached", || {
            Spi::run_with_args(
                &format!("SELECT {dblink}.dblink_connect($1, $2)"),
                &[name.as_str().into(), shard.server.as_str().into()],
            )
            .unwrap_or_else(|e| spi_error(caller, e))
        })
    };
    let disconnect = || {
        Spi::run_with_args(
            &format!("SELECT {dblink}.dblink_disconnect($1)"),
            &[name.as_str().into()],
        )
        .unwrap_or_else(|e| spi_error(caller, e))
    };
    if open && unfinished {
        disconnect();
    }
    if !open || unfinished {
        connect();
    }
    let try_send = || {
        Spi::get_one_with_args::<i32>(
            &format!("SELECT {dblink}.dblink_send_query($1, $2)"),
            &[name.as_str().into(), sql.into()],
        )
        .unwrap_or_else(|e| spi_error(caller, e))
            == Some(1)
    };
    UNFINISHED.with(|u| u.borrow_mut().insert(name.clone()));
    // A connection kept from an earlier search may have been broken since
    // (the shard restarted): opened again once.
    let sent = try_send() || {
        disconnect();
        connect();
        try_send()
    };
    if !sent {
        raise(
            PgSqlErrorCode::ERRCODE_CONNECTION_FAILURE,
            format!(
                "{caller}: shard {} of \"{parent}\" (server \"{}\") could not be sent the query; no ranking is returned without every shard",
                shard.partition, shard.server
            ),
        );
    }
}

/// The answer to what was sent to the shard, as rows of `columns`.
fn receive<T, F>(shard: &Shard, dblink: &str, columns: &str, row: &F, parent: &str, caller: &str) -> Vec<T>
where
    F: Fn(&pgrx::spi::SpiHeapTupleData) -> Result<T, pgrx::spi::Error>,
{
    let name = connection(shard);
    let get = format!("SELECT * FROM {dblink}.dblink_get_result($1) AS t({columns})");
    let rows = about_shard(shard, parent, caller, "failed", || {
        Spi::connect(|c| {
            let rows = c
                .select(&get, None, &[name.as_str().into()])?
                .map(|r| row(&r))
                .collect::<Result<Vec<T>, _>>()?;
            // dblink's end of the result: an empty set; then the connection
            // is free for the next query.
            let _ = c.select(&get, None, &[name.as_str().into()])?.len();
            Ok::<_, pgrx::spi::Error>(rows)
        })
        .unwrap_or_else(|e| spi_error(caller, e))
    });
    UNFINISHED.with(|u| u.borrow_mut().remove(&name));
    rows
}
