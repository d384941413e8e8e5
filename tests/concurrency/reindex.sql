-- REINDEX CONCURRENTLY while the others write and read.
\sleep 2000 ms
REINDEX INDEX CONCURRENTLY clips_motion;
