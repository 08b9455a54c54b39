# Chart of bench_relight's error-against-time CSV.
#   bench_relight --csv DIR && gnuplot -e "csv='DIR/relight_error_time.csv'; out='docs/images/relight_error_time.png'" bench/relight_error_time.gp
# Each point: one method at 1, 4, 16, 64 spp (labelled); the relight's time excludes the passes' render.
if (!exists("csv")) csv = 'relight_error_time.csv'
if (!exists("out")) out = 'relight_error_time.png'
set datafile separator ','
set terminal pngcairo size 900,600 font 'sans,11'
set output out
set logscale xy
set grid
set key top right
set xlabel 'time per frame (s), 320x180, 2 threads on a shared 2-core VM'
set ylabel 'RMS error of diffuse + specular / peak, against 256 spp with shadows'
set title 'Relight vs re-render after a lighting change (two new shadowing lights)'
plot csv using (strcol(1) eq 'relight' ? $3 : NaN):4 with linespoints lw 2 pt 7 lc 1 title 'relight (no shadows)', \
     csv using (strcol(1) eq 'relight+sss' ? $3 : NaN):4 with linespoints lw 2 pt 5 lc 2 title 'relight + screen-space shadows', \
     csv using (strcol(1) eq 'render' ? $3 : NaN):4 with linespoints lw 2 pt 9 lc 3 title 'full re-render', \
     csv using (strcol(1) eq 'render' ? $3 : NaN):4:(sprintf('%d spp', $2)) with labels offset 0,1 notitle
