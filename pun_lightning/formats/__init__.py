"""On-disk formats shared by the layers above: NUM shards and their manifest (``shards``), view banks
(``banks``). Writers and readers import the names, keys and checks from here and nowhere else.
"""
