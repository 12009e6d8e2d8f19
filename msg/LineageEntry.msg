# One line of a TopoMap's lineage: where the stored observations of a state of the previous map
# went at the re-fit that made this map (a split lists one old id against two new ones, a merge
# two old ids against one new one). A state that kept its id is not listed against itself.
uint32 old_id      # id of a state of the map before the re-fit (removed by it, or split by it)
uint32 new_id      # id of a state of this map (added by the re-fit, or the one a removed state went into)
float64 fraction   # share of old_id's stored observations that new_id explains now [1], in (0, 1]: sum_i w_old(i) w_new(i) / sum_i w_old(i) over the observations both fits used
