-- motion_index_check while the others write and read. Each outcome goes to
-- table check_log (so that one failure does not stop the later checks);
-- run.sh requires every one to be 'ok'.
\sleep 500 ms
DO $$
BEGIN
  PERFORM motion_index_check('clips_motion');
  INSERT INTO check_log VALUES (clock_timestamp(), 'ok');
EXCEPTION WHEN OTHERS THEN
  INSERT INTO check_log VALUES (clock_timestamp(), SQLERRM);
END $$;
