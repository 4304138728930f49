<?xml version="1.0"?>
<!-- a robot element without links -->
<robot name="hostile">
</robot>
