# nav_source: built in a later step
