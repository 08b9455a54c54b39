# Error against time for depth of field (docs/performance.md): bench_dof --csv FILE (or
# scripts/bench_dof_blender.sh, whose CSV adds Blender's rows), then
#   gnuplot -e "csv='FILE'; out='docs/images/dof_error_time.png'" bench/dof_chart.gp
set terminal pngcairo size 900,560 font "sans,11" noenhanced
set output out
set datafile separator ","
set logscale xy
set xlabel "seconds (post-process: including the sharp 16-spp render it starts from)"
set ylabel "RMSE against the 1024-spp thin-lens reference"
set key top right
set grid
set title "Depth of field on graphs/scenes/dof.json, 320x240 (2-core VM)"
plot csv using (strcol(1) eq "raytraced" ? $4 : 1/0):6 with linespoints lw 2 pt 7 title "ray-traced thin lens, frame (1..256 spp)", \
     csv using (strcol(1) eq "raytraced" ? $4 : 1/0):7 with linespoints lw 1 dt 2 pt 6 title "ray-traced, edge band", \
     csv using (strcol(1) eq "layered" ? $4 : 1/0):6 with points pt 9 ps 1.6 title "zdefocus layered, frame (layer_step 0.0625..0.5)", \
     csv using (strcol(1) eq "layered" ? $4 : 1/0):7 with points pt 8 ps 1.6 title "layered, edge band", \
     csv using (strcol(1) eq "gather" ? $4 : 1/0):6 with points pt 5 ps 1.6 title "zdefocus gather, frame", \
     csv using (strcol(1) eq "gather" ? $4 : 1/0):7 with points pt 4 ps 1.6 title "gather, edge band", \
     csv using (strcol(1) eq "blender" ? $4 : 1/0):6 with points pt 13 ps 1.6 title "Blender Defocus, frame (where installed)", \
     csv using (strcol(1) eq "blender" ? $4 : 1/0):7 with points pt 12 ps 1.6 title "Blender Defocus, edge band", \
     csv using (strcol(1) eq "sharp" ? $4 : 1/0):6 with points pt 3 ps 2 lc rgb "black" title "sharp (no depth of field), frame"
