# Chart of bench/relight/bounce_chart.py's CSV: error against time of the bounce's cut and resolution.
#   gnuplot -e "csv='DIR/bounce_chart.csv'; out='docs/images/relight_bounce_chart.png'" bench/relight/bounce_chart.gp
if (!exists("csv")) csv = 'bounce_chart.csv'
if (!exists("out")) out = 'relight_bounce_chart.png'
set datafile separator ','
set terminal pngcairo size 1100,520 font 'sans,10'
set output out
set multiplot layout 1,2 title "The Cycles relight recipe: the bounce's tree cut (0 to 0.4 rad) at 1, 2 and 4 pixels a side, after a light edit"
set logscale xy
set grid
set key top right font 'sans,8'
set xlabel 'seconds per evaluation (2 threads, shared 2-core VM)'
set ylabel 'RMSE against every emitter at every pixel / do-nothing RMSE'
set title 'error the approximations add'
scenes = "set seed-1 seed-3 seed-5"
plot for [f in "1 2 4"] for [i=1:words(scenes)] csv using \
       ((strcol(1) eq word(scenes, i) && $3 == f+0 && $2 > 0) ? $4 : NaN):5 with linespoints lc i \
       pt (f+0 == 1 ? 7 : f+0 == 2 ? 5 : 9) title sprintf('%s, %s px', word(scenes, i), f)
unset logscale y
set ylabel 'RMSE against Cycles relit\_move / do-nothing RMSE'
set title 'the recipe against Cycles (0 is perfect)'
plot for [f in "1 2 4"] for [i=1:words(scenes)] csv using \
       ((strcol(1) eq word(scenes, i) && $3 == f+0) ? $4 : NaN):6 with linespoints lc i \
       pt (f+0 == 1 ? 7 : f+0 == 2 ? 5 : 9) notitle
unset multiplot
