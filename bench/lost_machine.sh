# Sourced by the scripts that interrupt campaigns as a lost machine would: every process started
# under one setsid (its session id, found in /proc), and their killing. GNU parallel starts each
# job in a process group of its own, so a signal to parallel's group misses the shards, while a
# lost machine loses every one of them.
# The processes whose session id is $1.
processes_started_by() {
  local leader=$1 stat fields
  for stat in /proc/[0-9]*/stat; do
    read -r fields 2> /dev/null < "$stat" || continue  # a process gone since the glob
    fields=(${fields##*) })  # after "pid (comm) ": state ppid pgrp session ...
    [ "${fields[3]}" = "$leader" ] && { stat=${stat#/proc/}; echo "${stat%/stat}"; }
  done
  return 0
}
kill_all_started_by() {  # kill_all_started_by LEADER: SIGKILL to each of its processes until none is left
  local pids
  for _ in $(seq 50); do
    pids=$(processes_started_by "$1")
    [ -n "$pids" ] || return 0
    kill -KILL $pids 2> /dev/null || true
    sleep 0.02
  done
}
