# Error against time for vectorblur (from the motion pass) and the ray-traced motion blur on
# graphs/scenes/motion.json and motion_pan.json (docs/motion-blur.md); bench/motion_blur_prism.sh
# writes the CSV (shot,method,frame,band,ms) and runs this:
#   gnuplot -e "csv='FILE'; out='docs/images/motion_blur_prism.png'" bench/motion_blur_prism.gp
# y: RGB RMSE against the 1024-spp ray-traced blur as a fraction of the unblurred passes' (64 spp);
# x: the median time, vectorblur alone in memory and the ray-traced render whole (build and trace).
set terminal pngcairo size 900,560 font "sans,11" noenhanced
set output out
set datafile separator ","
set logscale x
set yrange [0.01:2]
set logscale y
set xlabel "milliseconds (320x240, 2-core shared VM)"
set ylabel "RMSE / the unblurred image's RMSE"
set key top right
set grid
set title "vectorblur against the renderer's ray-traced motion blur (1024-spp truth)"
isvb(m) = strstrt(m, "vectorblur") == 1
isrt(m) = strstrt(m, "ray-traced") == 1
plot csv using ((strcol(1) eq "motion" && isvb(strcol(2))) ? $5 : 1/0):3 with linespoints pt 7 ps 1.3 title "vectorblur, still camera (1 to 64 samples)", \
     csv using ((strcol(1) eq "motion_pan" && isvb(strcol(2))) ? $5 : 1/0):3 with linespoints pt 5 ps 1.3 title "vectorblur, panning camera", \
     csv using ((strcol(1) eq "motion" && isrt(strcol(2))) ? $5 : 1/0):3 with linespoints pt 6 ps 1.3 title "ray-traced, still camera (1 to 256 spp)", \
     csv using ((strcol(1) eq "motion_pan" && isrt(strcol(2))) ? $5 : 1/0):3 with linespoints pt 4 ps 1.3 title "ray-traced, panning camera", \
     0.5 with lines dt 2 lc rgb "black" title "0.5 of the unblurred error"
