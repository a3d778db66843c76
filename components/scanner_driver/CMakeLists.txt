# scanner_driver: built in a later step
