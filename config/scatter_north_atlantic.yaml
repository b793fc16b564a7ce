# Sea-state scatter diagram of a real ocean area: the stand-in for the device's (unknown) deployment site.
# PLACEHOLDER: replace with the scatter of the site the device is meant for (same layout).
#
# Source: IACS Recommendation No. 34 "Standard Wave Data" (1992, Rev. 1 June 2000, Corr. Nov. 2001),
#   Table 1: "Probability of sea-states in the North Atlantic described as occurrence per 100000
#   observations", derived from BMT's Global Wave Statistics (1986), areas 8, 9, 15 and 16. DNV-RP-C205
#   (Environmental conditions and environmental loads), Appendix C, gives a North Atlantic scatter from the
#   same areas of Global Wave Statistics. Checked: rows Hs 0.5-3.5 m and the first half of row 4.5 m
#   against a stored copy of the IACS text; every row and column total against the table's own SUM
#   entries (rows 3050, 22575, 23810, 19128, 13289, 8328, 4806, 2586, 1309, 626, 285, 124, 51, 21, 8, 3, 1;
#   total 100000, to rounding). Loaded and validated by gyropto_ros.waves.scatter.load_scatter.
name: North Atlantic (IACS Rec. 34 Table 1)
source: >-
  IACS Recommendation No. 34 Standard Wave Data (Rev. 1 2000, Corr. 2001), Table 1, from Global Wave
  Statistics (BMT 1986) areas 8, 9, 15, 16
hs: [0.5, 1.5, 2.5, 3.5, 4.5, 5.5, 6.5, 7.5, 8.5, 9.5, 10.5, 11.5, 12.5, 13.5, 14.5, 15.5, 16.5]   # significant wave height, bin centres [m] (bins 1 m wide)
tz: [1.5, 2.5, 3.5, 4.5, 5.5, 6.5, 7.5, 8.5, 9.5, 10.5, 11.5, 12.5, 13.5, 14.5, 15.5, 16.5, 17.5, 18.5]   # zero-crossing period, bin centres [s] (bins 1 s wide)
occurrence:   # per 100 000 observations; one row per hs, one column per tz
  - [0, 0, 1.3, 133.7, 865.6, 1186, 634.2, 186.3, 36.9, 5.6, 0.7, 0.1, 0, 0, 0, 0, 0, 0]   # Hs 0.5 m
  - [0, 0, 0, 29.3, 986, 4976, 7738, 5569.7, 2375.7, 703.5, 160.7, 30.5, 5.1, 0.8, 0.1, 0, 0, 0]   # Hs 1.5 m
  - [0, 0, 0, 2.2, 197.5, 2158.8, 6230, 7449.5, 4860.4, 2066, 644.5, 160.2, 33.7, 6.3, 1.1, 0.2, 0, 0]   # Hs 2.5 m
  - [0, 0, 0, 0.2, 34.9, 695.5, 3226.5, 5675, 5099.1, 2838, 1114.1, 337.7, 84.3, 18.2, 3.5, 0.6, 0.1, 0]   # Hs 3.5 m
  - [0, 0, 0, 0, 6, 196.1, 1354.3, 3288.5, 3857.5, 2685.5, 1275.2, 455.1, 130.9, 31.9, 6.9, 1.3, 0.2, 0]   # Hs 4.5 m
  - [0, 0, 0, 0, 1, 51, 498.4, 1602.9, 2372.7, 2008.3, 1126, 463.6, 150.9, 41, 9.7, 2.1, 0.4, 0.1]   # Hs 5.5 m
  - [0, 0, 0, 0, 0.2, 12.6, 167, 690.3, 1257.9, 1268.6, 825.9, 386.8, 140.8, 42.2, 10.9, 2.5, 0.5, 0.1]   # Hs 6.5 m
  - [0, 0, 0, 0, 0, 3, 52.1, 270.1, 594.4, 703.2, 524.9, 276.7, 111.7, 36.7, 10.2, 2.5, 0.6, 0.1]   # Hs 7.5 m
  - [0, 0, 0, 0, 0, 0.7, 15.4, 97.9, 255.9, 350.6, 296.9, 174.6, 77.6, 27.7, 8.4, 2.2, 0.5, 0.1]   # Hs 8.5 m
  - [0, 0, 0, 0, 0, 0.2, 4.3, 33.2, 101.9, 159.9, 152.2, 99.2, 48.3, 18.7, 6.1, 1.7, 0.4, 0.1]   # Hs 9.5 m
  - [0, 0, 0, 0, 0, 0, 1.2, 10.7, 37.9, 67.5, 71.7, 51.5, 27.3, 11.4, 4, 1.2, 0.3, 0.1]   # Hs 10.5 m
  - [0, 0, 0, 0, 0, 0, 0.3, 3.3, 13.3, 26.6, 31.4, 24.7, 14.2, 6.4, 2.4, 0.7, 0.2, 0.1]   # Hs 11.5 m
  - [0, 0, 0, 0, 0, 0, 0.1, 1, 4.4, 9.9, 12.8, 11, 7, 3.3, 1.3, 0.4, 0.1, 0]   # Hs 12.5 m
  - [0, 0, 0, 0, 0, 0, 0, 0.3, 1.4, 3.5, 5, 4.6, 3.3, 1.7, 0.7, 0.2, 0.1, 0]   # Hs 13.5 m
  - [0, 0, 0, 0, 0, 0, 0, 0.1, 0.4, 1.2, 1.8, 1.8, 1.3, 0.7, 0.3, 0.1, 0, 0]   # Hs 14.5 m
  - [0, 0, 0, 0, 0, 0, 0, 0, 0.1, 0.4, 0.6, 0.7, 0.5, 0.3, 0.1, 0.1, 0, 0]   # Hs 15.5 m
  - [0, 0, 0, 0, 0, 0, 0, 0, 0, 0.1, 0.2, 0.2, 0.2, 0.1, 0.1, 0, 0, 0]   # Hs 16.5 m
