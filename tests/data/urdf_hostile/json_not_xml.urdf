{"robot": {"name": "arm", "links": []}}
