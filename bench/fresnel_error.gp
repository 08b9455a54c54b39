# Chart of bench/fresnel_error's CSV: reflectance, absolute and relative error of Schlick's
# approximation against the exact dielectric Fresnel, against the angle of incidence.
#   gnuplot -e "csv='build/fresnel_error.csv'; out='docs/images/fresnel_schlick_error.png'" bench/fresnel_error.gp
if (!exists("csv")) csv = 'fresnel_error.csv'
if (!exists("out")) out = 'fresnel_schlick_error.png'
set terminal pngcairo size 900,1050 font 'sans,11'
set output out
set datafile separator ','
set key top left
set grid
set xrange [0:90]
set xtics 10
set multiplot layout 3,1 title "Schlick's approximation against exact Fresnel (dielectric seen from air)"

set ylabel 'reflectance F'
set yrange [0:1]
plot csv using 1:2 with lines lw 2 lc 1 title 'exact, n = 1.33 (water)', \
     csv using 1:3 with lines lw 2 lc 1 dt 2 title 'Schlick, n = 1.33', \
     csv using 1:6 with lines lw 2 lc 2 title 'exact, n = 1.5 (glass)', \
     csv using 1:7 with lines lw 2 lc 2 dt 2 title 'Schlick, n = 1.5', \
     csv using 1:10 with lines lw 2 lc 7 title 'exact, n = 2.4 (diamond)', \
     csv using 1:11 with lines lw 2 lc 7 dt 2 title 'Schlick, n = 2.4'

set ylabel '|Schlick - exact|'
set yrange [0:*]
plot csv using 1:4 with lines lw 2 lc 1 title 'n = 1.33', \
     csv using 1:8 with lines lw 2 lc 2 title 'n = 1.5', \
     csv using 1:12 with lines lw 2 lc 7 title 'n = 2.4'

set ylabel '|Schlick - exact| / exact  (%)'
set xlabel 'angle of incidence (degrees)'
plot csv using 1:($5*100) with lines lw 2 lc 1 title 'n = 1.33', \
     csv using 1:($9*100) with lines lw 2 lc 2 title 'n = 1.5', \
     csv using 1:($13*100) with lines lw 2 lc 7 title 'n = 2.4'
unset multiplot
