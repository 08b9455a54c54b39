# Error against time for zdefocus on the Cycles set (docs/dof.md, "A Cycles render"):
#   build/bench/bench_dof --cycles --runs 21 --threads 1 --csv FILE, then
#   gnuplot -e "csv='FILE'; out='docs/images/dof_cycles_error_time.png'" bench/dof_cycles_chart.gp
# y: RGB RMSE against Cycles' thin lens (dof.exr) as a fraction of the sharp image's; the dashed
# lines are issue 11's bounds (0.3 unclamped, 0.5 clamped).
set terminal pngcairo size 900,560 font "sans,11" noenhanced
set output out
set datafile separator ","
set logscale x
set xlabel "seconds (zdefocus alone, 192x128)"
set ylabel "RMSE / the sharp image's RMSE"
set yrange [0.25:0.7]
set key top right
set grid
set title "zdefocus on the Cycles set against Cycles' thin lens (2-core shared VM)"
plot csv using (strcol(1) eq "gather" ? $3 : 1/0):5 with points pt 5 ps 1.6 title "gather, unclamped", \
     csv using (strcol(1) eq "gather" ? $3 : 1/0):7 with points pt 4 ps 1.6 title "gather, clamped", \
     csv using (strcol(1) eq "layered" ? $3 : 1/0):5 with points pt 9 ps 1.6 title "layered (layer_step 0.0625..0.25), unclamped", \
     csv using (strcol(1) eq "layered" ? $3 : 1/0):7 with points pt 8 ps 1.6 title "layered, clamped", \
     0.3 with lines dt 2 lc rgb "black" title "issue 11: unclamped bound", \
     0.5 with lines dt 3 lc rgb "black" title "issue 11: clamped bound"
