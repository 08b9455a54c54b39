# Chart of bench_indirect's CSV: beauty RMSE against render time, log-log, for each indirect
# method and setting on the Lambert Cornell box, with Cycles 3.4's two figures from issue 17.
#   gnuplot -e "dir='bench-out'; images='docs/images'" bench/indirect.gp
# Cycles' curve is bench/cycles_cornell.sh's CSV (docs/images/cycles_cornell.csv: render wall time,
# 2 threads, against its own 4096-spp render) where Blender was installed; the issue's two points
# (bench/cycles34_issue17.csv) are drawn beside it.
if (!exists("dir")) dir = 'bench-out'
if (!exists("images")) images = '.'
if (!exists("src")) src = 'bench'
if (!exists("cycles")) cycles = images.'/cycles_cornell.csv'
set datafile separator ','
set terminal pngcairo size 1050,650 font 'sans,11' noenhanced
set output images.'/indirect_error_time.png'
set logscale xy
set grid
set key outside right top font 'sans,9'
set xlabel 'render time (s): CPU time / 2 threads, 128x128, on the shared 2-core VM'
set ylabel "beauty RMSE against each renderer's own reference\n(prism: the mean of two 2048-spp path renders; Cycles: its 4096-spp render)"
set title 'Indirect diffuse on the Lambert Cornell box: error against time'
f = dir.'/indirect.csv'
array names[9] = ['gather, indirect_samples 4', 'gather, indirect_samples 1', 'path', \
                  'gather, indirect_samples 2', 'path, roulette_depth 1', \
                  'photon, final gather 1, 50k', 'photon, final gather 1, 400k', \
                  'photon, estimate at the hit, 400k k=100', 'photon, estimate at the hit, 2M k=400']
plot for [i=1:9] f using ($1 == i - 1 ? $4 : NaN):5 with linespoints lw 2 pt i title names[i], \
     src.'/cycles34_issue17.csv' using 2:1 with points pt 12 ps 3 lw 3 lc rgb 'black' title 'Cycles 3.4 (issue 17 table)', \
     cycles using 2:3 with linespoints lw 3 pt 7 lc rgb 'black' title 'Cycles 3.4.1, measured (wall time)', \
     0.02 with lines dt 3 lc rgb 'gray' notitle, 0.005 with lines dt 3 lc rgb 'gray' notitle
