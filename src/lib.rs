//! pgmotion: search motion-capture libraries by example, in SQL.
use pgrx::prelude::*;

::pgrx::pg_module_magic!();
