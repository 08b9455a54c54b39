# Charts of bench_convergence's CSVs.
#   gnuplot -e "dir='bench-out'; images='docs/images'" bench/convergence.gp
# convergence.png: RMSE against render time, log-log, for the indirect pass and for soft shadows,
#   each with a line of slope -1/2 (error ∝ 1/sqrt(spp) ∝ 1/sqrt(time)) through its first point.
# reflection_depth.png: RMSE of the beauty against reflection depth (reference depth 8), and the
#   time of each depth.
if (!exists("dir")) dir = 'bench-out'
if (!exists("images")) images = '.'
set datafile separator ','
set terminal pngcairo size 900,600 font 'sans,11'

set output images.'/convergence.png'
set logscale xy
set grid
set key bottom left
set xlabel 'render time (s), 48x48, 2-core VM'
set ylabel 'RMSE against 4096 spp'
set title 'Monte Carlo error against time: 1 to 1024 spp'
# The first (1 spp) point of each method anchors its 1/sqrt line.
stats dir.'/convergence.csv' using ($2==1 && strcol(1) eq 'indirect' ? $3 : NaN):4 name 'I' nooutput
stats dir.'/convergence.csv' using ($2==1 && strcol(1) eq 'soft' ? $3 : NaN):4 name 'S' nooutput
plot dir.'/convergence.csv' using (strcol(1) eq 'indirect' ? $3 : NaN):4 with linespoints lw 2 pt 7 lc 1 title 'indirect diffuse (1 hemisphere sample / camera sample)', \
     dir.'/convergence.csv' using (strcol(1) eq 'soft' ? $3 : NaN):4 with linespoints lw 2 pt 5 lc 2 title 'soft shadow, light radius 0.5 (1 shadow ray / camera sample)', \
     [I_min_x:*] I_min_y*sqrt(I_min_x/x) with lines dt 2 lc 1 title 'slope -1/2', \
     [S_min_x:*] S_min_y*sqrt(S_min_x/x) with lines dt 2 lc 2 title 'slope -1/2'

set output images.'/reflection_depth.png'
unset logscale
set logscale y
set xlabel 'reflection depth (bounces)'
set ylabel 'RMSE of the beauty against depth 8'
set y2label 'render time (ms), 96x96, 1 spp'
set y2tics
set ytics nomirror
set key top right
set title 'Mirror box (every white wall and the ball reflect): error and time per bounce limit'
plot dir.'/bounces.csv' using 1:3 with linespoints lw 2 pt 7 lc 1 axes x1y1 title 'RMSE', \
     dir.'/bounces.csv' using 1:($2*1000) with linespoints lw 2 pt 5 lc 2 axes x1y2 title 'time (ms)'
