#!/bin/sh
# Runs a command and stops it (SIGSTOP) after $1 seconds, for good: a rank of an MPI job that hangs
# mid-run (a lost node). When the job is ended (mpirun signals this script), the stopped command is
# killed; it is killed anyway after two minutes.
seconds=$1
shift
"$@" &
pid=$!
trap 'kill -KILL $pid 2>/dev/null' EXIT
trap 'exit 1' TERM INT HUP
sleep "$seconds"
kill -STOP $pid 2>/dev/null
waited=0
while kill -0 $pid 2>/dev/null && [ $waited -lt 120 ]; do
  sleep 1
  waited=$((waited + 1))
done
