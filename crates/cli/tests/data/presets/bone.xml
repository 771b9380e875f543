<ColorMaps>
<ColorMap name="bone ramp" space="RGB">
<Point x="100" o="0" r="0" g="0" b="0"/>
<Point x="160" o="0.1" r="0.8" g="0.6" b="0.4"/>
<Point x="255" o="0.6" r="1" g="1" b="0.95"/>
<NaN r="1" g="0" b="0"/>
</ColorMap>
</ColorMaps>
