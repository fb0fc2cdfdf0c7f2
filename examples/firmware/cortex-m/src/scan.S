/* The LiDAR scan the example classifies, embedded in flash: the file SCAN_FILE (a SemanticKITTI
 * velodyne .bin, float32 x, y, z, remission per point).  On a robot the points come from the
 * sensor driver instead (README.md "On a real board"). */
    .section .rodata.scan, "a"
    .balign 8
    .global scan_points
scan_points:
    .incbin SCAN_FILE
    .global scan_points_end
scan_points_end:
    .byte 0
