"""placeholder"""
def manual_gradients(*a, **k):
    raise NotImplementedError
