# Sourced by the benches that time whole commands: one run under /usr/bin/time, and a median.
# measure CMD...: runs it (stdout dropped) and prints "wall cpu maxrss_kib" (CPU = user + system);
# the raw figures land in $work/time.txt, so the caller sets $work.
measure() {
  /usr/bin/time -f "%e %U %S %M" -o "$work/time.txt" "$@" >/dev/null
  awk '{printf "%s %.2f %s\n", $1, $2 + $3, $4}' "$work/time.txt"
}
# The median of the numbers on stdin, one a line.
median() { sort -g | awk '{v[NR] = $1} END {print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2}'; }
# col FILE C: the median of column C of FILE; ratio FILE A B: the median of column A over B, per line.
col() { awk -v c="$2" '{print $c}' "$1" | median; }
ratio() { awk -v a="$2" -v b="$3" '{print $a / $b}' "$1" | median; }
# alternate RUNS FILE: the caller's prism_cmd, oiio_cmd and, where $baseline is set, base_cmd (arrays)
# each run once to warm the page cache, then RUNS rounds of them in turn, so load that comes and
# goes falls on all alike. Each round is a line of FILE, "wall cpu rss" of each in that order (the
# baseline's 0 0 0 without one), and a line on stdout.
alternate() {
  local runs=$1 file=$2 i pw pc pm ow oc om bw bc bm
  measure "${prism_cmd[@]}" >/dev/null
  measure "${oiio_cmd[@]}" >/dev/null
  [ -n "$baseline" ] && measure "${base_cmd[@]}" >/dev/null
  : > "$file"
  for ((i = 0; i < runs; i++)); do
    read -r pw pc pm < <(measure "${prism_cmd[@]}")
    read -r ow oc om < <(measure "${oiio_cmd[@]}")
    bw=0 bc=0 bm=0
    [ -n "$baseline" ] && read -r bw bc bm < <(measure "${base_cmd[@]}")
    echo "$pw $pc $pm $ow $oc $om $bw $bc $bm" >> "$file"
    printf 'run %d: prism %.2f s wall, %.2f s CPU, %d MiB   oiiotool %.2f s, %.2f s, %d MiB' \
      "$i" "$pw" "$pc" $((pm / 1024)) "$ow" "$oc" $((om / 1024))
    [ -n "$baseline" ] && printf '   baseline %.2f s, %.2f s, %d MiB' "$bw" "$bc" $((bm / 1024))
    echo
  done
}
