# Error against time for vectorblur and Blender's Vector Blur node on make_motion.py's shots
# (docs/motion-blur.md):
#   build/bench/bench_motion_blur OUT/still OUT/pan --repeat 11 --csv FILE, then
#   gnuplot -e "csv='FILE'; out='docs/images/motion_blur_error_time.png'" bench/motion_blur.gp
# y: RGB RMSE against Cycles' 128-spp motion blur as a fraction of the unblurred image's; x: the
# median time of the blur alone (vectorblur in memory; Blender's compositor less the same graph
# without the node). The dashed line is issue 31's bound.
set terminal pngcairo size 900,560 font "sans,11" noenhanced
set output out
set datafile separator ","
set logscale x
set xlabel "milliseconds (320x240, 2-core shared VM)"
set ylabel "RMSE / the unblurred image's RMSE"
set yrange [0.25:1.5]
set key top right
set grid
set title "vectorblur against Cycles' motion blur, beside Blender's Vector Blur node"
isours(m) = strstrt(m, "vectorblur") == 1 && strstrt(m, "thread") == 0 && strstrt(m, "linear") == 0
isblender(m) = strstrt(m, "Blender Vector Blur") == 1
plot csv using ((strcol(1) eq "still" && isours(strcol(2))) ? $5 : 1/0):3 with points pt 7 ps 1.4 title "vectorblur, still camera (1 to 64 samples)", \
     csv using ((strcol(1) eq "pan" && isours(strcol(2))) ? $5 : 1/0):3 with points pt 5 ps 1.4 title "vectorblur, panning camera", \
     csv using ((strcol(1) eq "still" && isblender(strcol(2))) ? $5 : 1/0):3 with points pt 6 ps 1.4 title "Blender Vector Blur, still (its settings' grid)", \
     csv using ((strcol(1) eq "pan" && isblender(strcol(2))) ? $5 : 1/0):3 with points pt 4 ps 1.4 title "Blender Vector Blur, panning", \
     0.5 with lines dt 2 lc rgb "black" title "issue 31: at most 0.5"
