# local_mapper: built in a later step
