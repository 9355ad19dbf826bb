def read_results(*a): pass
class HDF5Writer: pass
