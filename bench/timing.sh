# Sourced by the benches that time whole commands: one run under /usr/bin/time, and a median.
# measure CMD...: runs it (stdout dropped) and prints "wall cpu maxrss_kib" (CPU = user + system);
# the raw figures land in $work/time.txt, so the caller sets $work.
measure() {
  /usr/bin/time -f "%e %U %S %M" -o "$work/time.txt" "$@" >/dev/null
  awk '{printf "%s %.2f %s\n", $1, $2 + $3, $4}' "$work/time.txt"
}
# The median of the numbers on stdin, one a line.
median() { sort -g | awk '{v[NR] = $1} END {print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2}'; }
