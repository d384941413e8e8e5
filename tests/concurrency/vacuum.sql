-- VACUUM while the others write and read.
\sleep 2000 ms
VACUUM clips;
