# Sourced: the processes of a session (setsid), found in /proc and killed, for the scripts that
# interrupt campaigns as a lost machine would.
# Every process of session $1. GNU parallel starts each job in a process group of its own, so a
# signal to parallel's group misses the shards: a lost machine loses the whole session.
session_processes() {
  local session=$1 stat fields
  for stat in /proc/[0-9]*/stat; do
    read -r fields 2> /dev/null < "$stat" || continue  # a process gone since the glob
    fields=(${fields##*) })  # after "pid (comm) ": state ppid pgrp session ...
    [ "${fields[3]}" = "$session" ] && { stat=${stat#/proc/}; echo "${stat%/stat}"; }
  done
  return 0
}
kill_session() {  # kill_session SESSION: SIGKILL to each of its processes until none is left
  local pids
  for _ in $(seq 50); do
    pids=$(session_processes "$1")
    [ -n "$pids" ] || return 0
    kill -KILL $pids 2> /dev/null || true
    sleep 0.02
  done
}
