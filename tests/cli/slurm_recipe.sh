#!/usr/bin/env bash
# The README's Slurm recipe ("Campaigns across machines") run on a real Slurm: a one-node cluster
# started here (munged, slurmctld, slurmd, all their files in a scratch folder), the README's job
# array script and its dependent merge job submitted with sbatch as the README writes them, then
# the merged folder compared byte for byte with one `starcal run` of the same frames.
# Failure handling on the engine, also from the README's text: one array task is scancelled while
# it runs; a merge of the unfinished campaign must refuse and name that shard; the README's
# recovery (the task resubmitted with --resume, the stuck merge job cancelled, a new one submitted
# after the resumed task) must still give the bytes of one run.
# Skips (exit 77) only when Slurm or munge is not installed or their daemons cannot start here.
# Usage: slurm_recipe.sh <starcal binary> <README.md>
set -euo pipefail
starcal=$(realpath "$1")
readme=$2
cancelled=2   # the array task scancelled mid-way

skip() { echo "SKIP: $*"; exit 77; }
status=0
fail() { echo "FAIL: $*"; status=1; }
die() { echo "FAIL: $*" >&2; exit 1; }  # stderr: also seen from inside $(...)

for tool in munged slurmctld slurmd sbatch squeue scontrol scancel sinfo; do
  command -v "$tool" > /dev/null || skip "$tool not found (Debian slurm-wlm and munge, installed by .ci/install-deps)"
done

work=$(mktemp -d)
# munged wants every directory above its socket searchable by all (mktemp -d makes it 0700).
chmod 755 "$work"
cluster=$work/cluster campaign=$work/campaign
mkdir -p "$cluster/state" "$cluster/spool" "$campaign"

# --- Clean-up, whatever happens: jobs cancelled, daemons stopped by their pid files, scratch gone --
stop_pid_files() {  # SIGTERM to each, then SIGKILL to any still there after 10 s
  local file pid pids=()
  for file in "$@"; do
    [ -s "$file" ] && pid=$(cat "$file") && kill "$pid" 2> /dev/null && pids+=("$pid")
  done
  for _ in $(seq 50); do
    any_alive "${pids[@]}" || return 0
    sleep 0.2
  done
  kill -KILL "${pids[@]}" 2> /dev/null || true
}
any_alive() { local pid; for pid in "$@"; do kill -0 "$pid" 2> /dev/null && return 0; done; return 1; }
stop_cluster() {
  if [ -s "$cluster/slurmctld.pid" ]; then
    # Every job of this private cluster (SLURM_CONF is ours): a running task would outlive slurmd.
    mapfile -t jobs < <(squeue -h -o %A 2> /dev/null | sort -u)
    [ ${#jobs[@]} -eq 0 ] || scancel "${jobs[@]}" 2> /dev/null || true
    for _ in $(seq 50); do [ -z "$(squeue -h 2> /dev/null)" ] && break; sleep 0.2; done
  fi
  stop_pid_files "$cluster/slurmd.pid" "$cluster/slurmctld.pid"
  stop_pid_files "$cluster/munged.pid"  # last: the Slurm daemons authenticate until they are gone
}
trap 'stop_cluster; rm -rf "$work"' EXIT
trap 'exit 130' INT TERM

# --- The campaign's size, from the binary's speed ---------------------------------------------------
# Each shard should run for seconds: long enough for scancel to catch it mid-way, short enough for
# a test of a minute or two. A sanitizer build is ~20 times slower than the plain one, so the
# frames per shard come from timing 20 (start-up included, so an underestimate): ~6 s worth,
# 20 to 200 frames (200 for the plain build here, 20 for the ASan one).
t0=$(date +%s%N)
"$starcal" run --frames 20 --seed 1 --save-frames none --quiet --out "$work/probe" > /dev/null || die "starcal run fails"
t1=$(date +%s%N)
shard_frames=$((6 * 20 * 1000000000 / (t1 - t0 + 1)))
shard_frames=$((shard_frames < 20 ? 20 : shard_frames > 200 ? 200 : shard_frames))
frames=$((4 * shard_frames))
echo "campaign of $frames frames in 4 shards (20 frames took $(((t1 - t0) / 1000000)) ms)"

# --- The recipe, from the README's text -----------------------------------------------------------
section=$(sed -n '/^## Campaigns across machines/,/^## /p' "$readme")
sh_block() {  # the n-th ```sh block of the section
  printf '%s\n' "$section" | awk -v want="$1" '
    /^```/ { if (inside) { inside = 0; next } if ($0 ~ /^```sh/) { n++; inside = 1; next } }
    inside && n == want'
}
script="" submit="" recover=""
for n in 1 2 3 4 5 6; do
  block=$(sh_block "$n")
  case "$block" in
    '#!/bin/bash'*) script=$block ;;
    *'--dependency=afterok:'*) submit=$block ;;
    *scancel*) recover=$block ;;
  esac
done
[ -n "$script" ] || die "no job array script (a sh block starting #!/bin/bash) in $readme"
[ -n "$submit" ] || die "no submission block (sbatch ... --dependency=afterok:...) in $readme"
[ -n "$recover" ] || die "no recovery block (sbatch --array=... --resume, scancel, sbatch) in $readme"
# Scaled down, changing only this, on the extracted text: 100000 frames -> $frames (sized
# above); 16 shards -> 4 (the whole word 16: --array=1-16 and /16); ./build/starcal -> the binary
# under test (the job runs in a scratch folder, not the checkout).
scale() { sed -e "s/--frames 100000/--frames $frames/" -e 's/\b16\b/4/g' -e "s#\./build/starcal#$starcal#g"; }
script=$(printf '%s\n' "$script" | scale)
submit=$(printf '%s\n' "$submit" | scale)
recover=$(printf '%s\n' "$recover" | scale)
script_name=$(printf '%s\n' "$submit" | head -1 | grep -o '[^ ]*\.sh') || die "the submission block's first line names no script"

# --- A one-node cluster on localhost ---------------------------------------------------------------
free_port() {  # a TCP port nothing listens on (another Slurm may hold 6817/6818)
  local port
  for port in $(shuf -i 20000-60000 -n 100); do
    [ -z "$(ss -Hltn "( sport = :$port )" 2> /dev/null)" ] && [ "$port" != "${1:-}" ] && { echo "$port"; return; }
  done
  return 1
}
ctld_port=$(free_port) && slurmd_port=$(free_port "$ctld_port") || skip "no free TCP port for slurmctld/slurmd"

# A fresh key: a cluster of its own, whatever munge key the machine has.
dd if=/dev/urandom of="$cluster/munge.key" bs=1024 count=1 status=none
chmod 600 "$cluster/munge.key"
munged --key-file="$cluster/munge.key" --socket="$cluster/munge.socket" --pid-file="$cluster/munged.pid" \
       --log-file="$cluster/munged.log" --seed-file="$cluster/munged.seed" 2> "$cluster/munged.err" ||
  skip "munged cannot start here: $(tail -1 "$cluster/munged.err")"

# root runs everything (no slurm user in a container); no cgroups (proctrack/linuxproc,
# task/none): a container has none to give; no accounting daemon (job states come from
# scontrol, which keeps finished jobs MinJobAge = 300 s). config_overrides: the node is what this
# file says (2 CPUs, 4 GB, what the README's script asks for) whatever the machine reports, so a
# smaller CI machine does not drain it. SlurmctldHost must be this host's name.
cat > "$cluster/slurm.conf" <<EOF
ClusterName=starcal-test
SlurmctldHost=$(hostname -s)(127.0.0.1)
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$cluster/munge.socket
StateSaveLocation=$cluster/state
SlurmdSpoolDir=$cluster/spool
SlurmctldPidFile=$cluster/slurmctld.pid
SlurmdPidFile=$cluster/slurmd.pid
SlurmctldLogFile=$cluster/slurmctld.log
SlurmdLogFile=$cluster/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
SwitchType=switch/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
SlurmdParameters=config_overrides
ReturnToService=2
KillWait=5
MailProg=/bin/true
NodeName=localhost NodeAddr=127.0.0.1 CPUs=2 RealMemory=4096 State=UNKNOWN
PartitionName=test Nodes=localhost Default=YES MaxTime=INFINITE State=UP
EOF
# Slurm's commands read only this cluster; nothing inherited from a job this test might run in.
unset "${!SLURM_@}"
export SLURM_CONF=$cluster/slurm.conf
last_error() { grep -h -i 'error\|fatal' "$@" 2> /dev/null | grep -v -i pmix | tail -1; }
slurmctld 2> "$cluster/slurmctld.err" || skip "slurmctld cannot start here: $(last_error "$cluster"/slurmctld.*)"
slurmd -N localhost 2> "$cluster/slurmd.err" || skip "slurmd cannot start here: $(last_error "$cluster"/slurmd.*)"
for _ in $(seq 150); do
  [ "$(sinfo -h -n localhost -o %t 2> /dev/null)" = idle ] && break
  sleep 0.2
done
[ "$(sinfo -h -n localhost -o %t 2> /dev/null)" = idle ] ||
  skip "the Slurm node did not come up idle in 30 s: $(last_error "$cluster"/slurm*.log)"
echo "one-node Slurm cluster up (slurmctld port $ctld_port, slurmd port $slurmd_port)"

# --- Helpers on jobs -------------------------------------------------------------------------------
field() { scontrol -o show job "$1" 2> /dev/null | grep -o "$2=[^ ]*" | head -1 | cut -d= -f2; }
wait_gone() {  # until the job (every task of an array) has left the queue, at most $2 s
  local deadline=$((SECONDS + $2))
  while [ -n "$(squeue -h -j "$1" 2> /dev/null)" ]; do
    [ $SECONDS -lt $deadline ] || { squeue; die "job $1 still queued after $2 s"; }
    sleep 0.2
  done
}
expect_done() {  # job or task id: COMPLETED with exit code 0
  local state code
  state=$(field "$1" JobState) code=$(field "$1" ExitCode)
  [ "$state" = COMPLETED ] && [ "$code" = 0:0 ] ||
    { fail "job $1 ended $state, exit code $code:"; cat "$campaign"/slurm-"$1".out 2> /dev/null || true; }
}
run_readme() {  # one README line, its <placeholders> filled in; prints the job id sbatch gives
  local line=$1 output
  line=${line//<array job id>/${array:-}}
  line=${line//<merge job id>/${merge:-}}
  line=${line//<resumed job id>/${resumed:-}}
  echo "README: $line" >&2
  output=$(cd "$campaign" && eval "$line") || die "exit $? from: $line"
  printf '%s\n' "$output" >&2
  printf '%s\n' "$output" | sed -n 's/^Submitted batch job \([0-9]*\)$/\1/p'
}
frames_done() { find "$campaign/shard-$cancelled" -name '*.id.json' 2> /dev/null | wc -l; }

# --- One run of the same frames: the reference ---------------------------------------------------
# The script's starcal command without its shard and folder (continuation lines joined).
reference=$(printf '%s\n' "$script" | sed -e ':a' -e '/\\$/{N;s/\\\n//;ba' -e '}' | grep -F "$starcal" |
            sed -e 's/--shard [^ ]*//' -e 's/--out [^ ]*//' -e 's/"\$@"//')
(cd "$work" && eval "$reference --out whole") > /dev/null || die "the reference run failed: $reference"

# --- The campaign, as the README submits it ----------------------------------------------------------
printf '%s\n' "$script" > "$campaign/$script_name"
mapfile -t submit_lines < <(printf '%s\n' "$submit" | grep -v '^ *$')
[ ${#submit_lines[@]} -eq 2 ] || die "the submission block should be 2 lines (array, merge), it is: $submit"
array=$(run_readme "${submit_lines[0]}")
[ -n "$array" ] || die "no job id from: ${submit_lines[0]}"
merge=$(run_readme "${submit_lines[1]}")
[ -n "$merge" ] || die "no job id from: ${submit_lines[1]}"

# Task $cancelled is cancelled once it has finished a frame: it is then mid-way, as its first
# frame comes within a fraction of a second and the shard's $((frames / 4)) take a second or more.
deadline=$((SECONDS + 120))
until [ "$(field "${array}_$cancelled" JobState)" = RUNNING ] && [ "$(frames_done)" -gt 0 ]; do
  [ $SECONDS -lt $deadline ] || { squeue; die "task ${array}_$cancelled not running a frame after 120 s"; }
  sleep 0.1
done
scancel "${array}_$cancelled"
wait_gone "$array" 120
echo "task ${array}_$cancelled scancelled; it had done $(frames_done) of $((frames / 4)) frames"
[ "$(field "${array}_$cancelled" JobState)" = CANCELLED ] ||
  die "task ${array}_$cancelled ended $(field "${array}_$cancelled" JobState), not CANCELLED: the cancel did not catch it running"
[ ! -e "$campaign/shard-$cancelled/summary.json" ] ||
  die "shard-$cancelled was complete before the cancel reached it: raise \$frames so a shard runs longer"
for k in 1 2 3 4; do [ "$k" -eq $cancelled ] || expect_done "${array}_$k"; done
# slurmctld finds the dependency broken on its next look at the queue, not at once.
for _ in $(seq 150); do
  reason=$(squeue -h -j "$merge" -o %r)
  [ "$reason" = DependencyNeverSatisfied ] && break
  sleep 0.2
done
[ "$reason" = DependencyNeverSatisfied ] ||
  fail "merge job $merge waits with reason '$reason' 30 s after the cancel, the README says DependencyNeverSatisfied"

# --- A merge of the unfinished campaign refuses and names the shard ----------------------------------
merge_command=$(printf '%s\n' "${submit_lines[1]}" | sed -n 's/.*--wrap "\(.*\)".*/\1/p')
# (Waited for by polling, as sbatch --wait polls only every few seconds.)
unfinished=$(cd "$campaign" && sbatch --parsable --wrap "$merge_command") || die "sbatch refused the merge job"
wait_gone "$unfinished" 60
[ "$(field "$unfinished" JobState)" = FAILED ] ||
  fail "a merge job with shard $cancelled incomplete ended $(field "$unfinished" JobState), not FAILED"
said=$(cat "$campaign/slurm-$unfinished.out" 2> /dev/null || true)
[[ "$said" == *"shard $cancelled/4 is not complete"* ]] ||
  fail "the merge of an unfinished campaign did not name shard $cancelled/4 as not complete; it said: $said"
mv "$campaign/shard-$cancelled" "$work/aside"
set +e
said=$(cd "$campaign" && eval "$merge_command" 2>&1)
code=$?
set -e
mv "$work/aside" "$campaign/shard-$cancelled"
[ "$code" -ne 0 ] && [[ "$said" == *"shard $cancelled/4 is missing"* ]] ||
  fail "a merge without shard-$cancelled exited $code and did not name shard $cancelled/4 as missing; it said: $said"
[ ! -e "$campaign/campaign" ] || fail "a refused merge left a campaign folder behind"

# --- The README's recovery: the task with --resume, the stuck merge replaced ------------------------
# The frames done before the cancel, with their times: --resume must keep them, not redo them.
kept() { find "$campaign/shard-$cancelled" -name '*.id.json' -printf '%f %T@\n' | sort; }
done_before=$(kept)
mapfile -t recover_lines < <(printf '%s\n' "$recover" | grep -v '^ *$')
[ ${#recover_lines[@]} -eq 3 ] || die "the recovery block should be 3 lines (resume, scancel, merge), it is: $recover"
# The README's example shard number becomes the one cancelled here.
resubmit=$(printf '%s\n' "${recover_lines[0]}" | sed "s/--array=[0-9]*/--array=$cancelled/")
resumed=$(run_readme "$resubmit")
[ -n "$resumed" ] || die "no job id from: $resubmit"
run_readme "${recover_lines[1]}" > /dev/null
merge2=$(run_readme "${recover_lines[2]}")
[ -n "$merge2" ] || die "no job id from: ${recover_lines[2]}"
wait_gone "$merge2" 120
expect_done "${resumed}_$cancelled"
expect_done "$merge2"
[ "$(field "$merge" JobState)" = CANCELLED ] || fail "the first merge job $merge ended $(field "$merge" JobState), not CANCELLED"
missing=$(comm -23 <(printf '%s\n' "$done_before") <(kept) | wc -l)
[ "$missing" -eq 0 ] || fail "$missing frames done before the cancel were redone or lost by --resume"

stop_cluster

# --- The merged folder against one run ---------------------------------------------------------------
for file in "$work"/whole/summary.json "$work"/whole/frames.csv "$work"/whole/calibration_*.json "$work"/whole/calibration_*.yaml; do
  name=$(basename "$file")
  cmp -s "$file" "$campaign/campaign/$name" || fail "campaign/$name differs from one run's (or is missing)"
done
theirs=$(cd "$campaign/campaign" 2> /dev/null && ls calibration_* summary.json | sort | tr '\n' ' ')
ours=$(cd "$work/whole" && ls calibration_* summary.json | sort | tr '\n' ' ')
[ "$theirs" = "$ours" ] || fail "the merged folder holds '$theirs', one run '$ours'"
[ $status -eq 0 ] && echo "PASS: the README's Slurm recipe ($frames frames, 4 tasks, one scancelled and resumed) merges to one run's bytes"
exit $status
