# map_merger: built in a later step
